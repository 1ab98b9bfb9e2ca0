// Truncated nuclear norm regularization (Hu, Zhang, Ye, Li & He 2013;
// survey Sec. 5.1.1, Eq. 16): minimize only the tail of the spectrum,
//
//   min_X ||X||_r = sum_{i > r} sigma_i(X)   s.t.  P_Omega(X) = P_Omega(M),
//
// leaving the r leading singular values free (no over-shrinking of the
// dominant motion). Since ||X||_r = ||X||_* - max_{A A^T = I, B B^T = I} tr(A X B^T)
// (A: r x F, B: r x 3M), it is solved by the two-step scheme of Hu et al.:
//   outer l: A_l, B_l = the leading r left/right singular vectors of X_l
//   inner (TNNR-ADMM, survey Sec. 8.3): with the split X = W,
//     min ||X||_* - tr(A_l W B_l^T)  s.t.  X = W,  P_Omega(W) = P_Omega(M)
//     X <- D_{1/beta}(W - Y/beta)                         Eq. 40
//     W <- X + (A_l^T B_l + Y)/beta,  then W_Omega = M_Omega
//     Y <- Y + beta (X - W)
// until ||X_{k+1} - X_k||_F / ||M||_F < tolerance; then the next outer step.
// The column mean is taken out first (re-estimated at each outer step from
// the current completion) so the free leading components describe motion,
// not the mean pose.
//
// r: `rank` if > 0 (default 8), else the smallest r whose leading singular
// values hold `energy` of the centred, interpolated window's energy (clamped
// to [1, 3M - 1]). The leading r components are free, so a long gap is only
// determined by the tail penalty: with r from energy 0.999 (r ~ 35 on HDM)
// long gaps came out at ~100 mm, with r = 2..8 at 10-12 mm (85_02 and HDM,
// cut gaps), hence the fixed default. 1/beta = threshold_ratio * sigma_1 (a scale, not a model
// parameter: the constrained problem's solution does not depend on beta).
// Summary: iterations = inner iterations summed, final_residual = last
// relative change, rank = r, notes = outer steps.
// Cost: iterations x O(F (3M)^2).
#ifndef MEND_STREAMING_SOLVERS_TRUNCATED_NUCLEAR_H_
#define MEND_STREAMING_SOLVERS_TRUNCATED_NUCLEAR_H_

#include <memory>

#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct TruncatedNuclearOptions {
  int rank = 8;                  // r; 0 = from `energy` (see above)
  double energy = 0.999;         // share of energy the free components hold, in (0, 1)
  int outer_iterations = 4;      // A_l, B_l updates (>= 1)
  int max_inner_iterations = 150;  // ADMM iterations per outer step (>= 1)
  double threshold_ratio = 0.05;   // 1/beta relative to sigma_1 (> 0)
  double tolerance = 1e-4;         // relative change ending an inner loop (> 0)
  Status Validate() const;
};

class TruncatedNuclearSolver final : public WindowSolver {
 public:
  explicit TruncatedNuclearSolver(TruncatedNuclearOptions options) : options_(options) {}
  std::string name() const override { return "truncated_nuclear"; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  TruncatedNuclearOptions options_;
};

// Parameters: rank, energy, outer_iterations, max_inner_iterations,
// threshold_ratio, tolerance.
Result<std::unique_ptr<WindowSolver>> MakeTruncatedNuclearSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_TRUNCATED_NUCLEAR_H_
