// Tucker tensor completion ("tucker", survey Eq. 36) and its temporal
// nuclear-norm variant ("tucker_tnn", Eq. 37) on the marker tensor
// T in R^{F x M x 3} (Sec. 3.3, marker_tensor.h).
//
// Model: T ~ 1 mu^T + G x_1 A1 x_2 A2 x_3 A3 with core G (R1 x R2 x R3),
// orthonormal factors A1 (F x R1, time), A2 (M x R2, markers), A3 (3 x R3,
// coordinates) and a free per-coordinate offset mu (the centring, a block of
// its own so that an offset plus an exactly low-rank tensor is recovered
// exactly). Problem (36), with (37) adding the temporal nuclear norm:
//   min 1/2 || X - 1 mu^T - [[G; A1, A2, A3]] ||_F^2  [+ lambda || X_(1) ||_*]
//   s.t. P_Omega(X) = P_Omega(T),  A_n^T A_n = I.
// Solved by proximal block coordinate descent (Prox-BCD, survey Alg. 5) over
// the blocks mu, (A1, G, X), A2, A3, G:
//   (A1, G, X): with H = G x_2 A2 x_3 A3 fixed, the product A1 G and the
//       missing entries minimised together, i.e. each frame's temporal row by
//       least squares on that frame's OBSERVED entries; then A1 G = Q R gives
//       the orthonormal A1 = Q and the core R G (the model is unchanged). The
//       missing entries take the model's values. Solving the temporal block on
//       the observed entries directly (not by EM imputation) is what makes
//       long gaps converge in tens of sweeps rather than thousands;
//   A_n = polar( Y_(n) (x_{m != n} A_m) G_(n)^T + rho s_n A_n,k ), n = 2, 3
//       (orthogonal Procrustes; s_n = ||Y_(n) (...) G_(n)^T||_F / sqrt(R_n)
//       makes rho scale free),
//   G   = ( Y x_1 A1^T x_2 A2^T x_3 A3^T + rho G_k ) / (1 + rho),
// with Y = X - 1 mu^T and mu = column mean of X - model. For tucker_tnn the X
// block is followed by one singular value thresholding of the centred mode-1
// unfolding (survey Sec. 8.2), D_tau(Y_(1)) = U max(S - tau, 0) V^T, and the
// observed entries are put back: an inexact (one proximal step) solution of
// the X subproblem of (37), whose exact solution has no closed form under the
// constraint; the returned window is that X. lambda is given relative to the
// largest singular value of the starting window (nuclear_weight), so the same
// value works on any window.
//
// Start: missing entries from the warm start's completion or linear
// interpolation; factors from a truncated HOSVD of the centred start (A2, A3
// from the mode-2 and mode-3 Gram matrices, A1 from the mode-1 singular
// vectors of Y x_2 A2^T x_3 A3^T). Deterministic.
//
// Ranks: given values are used (clamped so that each R_n <= product of the
// other two and <= the mode size); 0 (default for R1 and R2) picks the
// smallest rank whose leading singular values of that mode's unfolding of the
// centred start hold `energy` of its energy (R1 capped at max_time_rank). R3
// defaults to 3 (no compression of x y z).
//
// Stopping: relative change of the completed window below `tolerance`
// (kConverged) or max_iterations sweeps (kMaxIterations, converged = false,
// best iterate returned). final_residual is that change; objective the final
// 1/2 ||P_Omega(X - model)||^2 (mm^2) [+ lambda ||Y_(1)||_*].
//
// Cost per sweep: O(F * 3M * (R1 + R2 R3) + P R1^3), P distinct missing-marker
// patterns, plus, for tucker_tnn, a 3M x 3M
// Gram and eigendecomposition, O(F (3M)^2 + (3M)^3); memory O(F * 3M).
#ifndef MEND_STREAMING_SOLVERS_TUCKER_COMPLETION_H_
#define MEND_STREAMING_SOLVERS_TUCKER_COMPLETION_H_

#include <memory>
#include <string>

#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct TuckerOptions {
  int time_rank = 0;        // R1; 0 = automatic
  int marker_rank = 0;      // R2; 0 = automatic
  int coordinate_rank = 3;  // R3, 1..3
  double energy = 0.999;    // share of each mode's energy for automatic ranks
  int max_time_rank = 60;   // cap of the automatic R1
  double proximal = 0.0;    // rho of Prox-BCD (0 = plain BCD / HOOI-style sweeps)
  double nuclear_weight = 0.0;  // lambda / sigma_1(start) of Eq. 37; 0 = Eq. 36
  double ridge = 1e-9;      // Tikhonov weight on the temporal rows, relative to the mean
                            // eigenvalue of the basis Gram (shrinks ill-determined frames)
  int max_iterations = 500;
  double tolerance = 1e-6;  // on the relative change of the completed window

  // OK, or InvalidArgument naming the bad field.
  Status Validate() const;
};

class TuckerCompletionSolver final : public WindowSolver {
 public:
  TuckerCompletionSolver(std::string name, const TuckerOptions& options)
      : name_(std::move(name)), options_(options) {}
  std::string name() const override { return name_; }
  const TuckerOptions& options() const { return options_; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  std::string name_;
  TuckerOptions options_;
};

// Registry factories. Parameters: r1, r2, r3, energy, max_time_rank, rho,
// max_iterations, tolerance; tucker_tnn also lambda (default 0.01).
Result<std::unique_ptr<WindowSolver>> MakeTuckerSolver(const SolverParams& params);
Result<std::unique_ptr<WindowSolver>> MakeTuckerTnnSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_TUCKER_COMPLETION_H_
