// CP tensor completion ("cp", survey Eq. 33) and its smooth variant
// ("smooth_cp", Eq. 34) on the marker tensor T in R^{F x M x 3} (Sec. 3.3,
// marker_tensor.h).
//
// Model: T ~ sum_{r=1..R} a_r o b_r o c_r, with A (F x R, time), B (M x R,
// markers), C (3 x R, coordinates); B and C have unit-norm columns and A
// carries the weights lambda_r (Eq. 33's normalisation). The problem
//   min_{X, A, B, C} 1/2 || X - [[A, B, C]] ||_F^2 + alpha/2 || D A ||_F^2
//   s.t. P_Omega(X) = P_Omega(T)
// is solved by block coordinate descent (survey Sec. 8.5, Alg. 5) over the
// blocks mu (a free per-coordinate offset, so that an offset plus an exact CP
// tensor is recovered exactly), (A, X), B and C:
//   (A, X): A and the missing entries minimised together, which makes each
//       frame's row a_f a least-squares fit to that frame's OBSERVED entries,
//         a_f = argmin sum_{(m,c) observed} (x_fmc - mu_mc - sum_r a_fr b_mr c_cr)^2,
//       after which the model fills the missing entries. For smooth_cp the
//       penalty couples neighbouring frames and the block is one block-
//       tridiagonal solve (block Thomas, O(F R^3));
//   B = X_(2) (C (.) A) (A^T A * C^T C)^-1,  C = X_(3) (B (.) A) (A^T A * B^T B)^-1
//       on the filled X (exact ALS updates; with the missing entries at the
//       model's values this is the EM / majorisation step of the masked fit).
// D is the first-difference operator on the temporal factor: the quadratic 1D
// total-variation penalty of Eq. 34 applied to time only (smoothness over
// markers or coordinates has no meaning). Because B and C have unit columns
// the penalty is alpha ||D a_r||^2 with a_r carrying the component's scale,
// i.e. Eq. 34 with alpha_1 = alpha * lambda_r^2. Solving the temporal block on
// the observed entries directly (rather than by EM imputation) is what makes
// long gaps converge in tens of sweeps instead of thousands.
//
// The missing entries start from the warm start's
// completion or from linear interpolation in time; the factors from a
// deterministic seeded initialisation (the same window always gives the same
// answer).
//
// Rank: `rank` > 0 is used as given; 0 (default) picks
//   R = clamp(3 * r_1, 3, max_rank),
// with r_1 the number of singular values of the centred, interpolated mode-1
// unfolding holding `energy` of its energy: a CP term has a single coordinate
// vector c_r, so a pose space of dimension r_1 needs about 3 r_1 terms.
//
// Stopping: the relative change of the centred completed window,
// ||X_k - X_{k-1}||_F / ||X_k||_F, below `tolerance` (kConverged), or
// `max_iterations` sweeps (kMaxIterations, converged = false, best iterate
// returned). summary.final_residual is that relative change; summary.objective
// the final 1/2 ||P_Omega(X - model)||^2 (mm^2) plus the penalty.
//
// Cost per sweep: O(F * 3M * R + P R^3) with P distinct missing-marker
// patterns (O(F R^3) for smooth_cp); memory O(F * 3M) (+ F R^2 for smooth_cp).
#ifndef MEND_STREAMING_SOLVERS_CP_COMPLETION_H_
#define MEND_STREAMING_SOLVERS_CP_COMPLETION_H_

#include <cstdint>
#include <memory>
#include <string>

#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct CpOptions {
  int rank = 0;                 // R; 0 = automatic (see above)
  int max_rank = 60;            // cap of the automatic rank
  double energy = 0.9999;       // share of mode-1 energy for the automatic rank
  double smoothness = 0.0;      // alpha (Eq. 34); 0 = plain CP (Eq. 33)
  double ridge = 1e-3;          // Tikhonov weight on the temporal rows, relative to the mean
                                // eigenvalue of the basis Gram (shrinks ill-determined frames)
  int max_iterations = 200;     // smooth_cp's factory default: 60 (see MakeSmoothCpSolver)
  double tolerance = 1e-5;      // on the relative change of the completed window
  uint64_t seed = 1;            // factor initialisation

  // OK, or InvalidArgument naming the bad field.
  Status Validate() const;
};

class CpCompletionSolver final : public WindowSolver {
 public:
  CpCompletionSolver(std::string name, const CpOptions& options) : name_(std::move(name)), options_(options) {}
  std::string name() const override { return name_; }
  const CpOptions& options() const { return options_; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  std::string name_;
  CpOptions options_;
};

// Registry factories. Parameters: rank, max_rank, energy, max_iterations,
// tolerance, seed, and for smooth_cp also alpha (default 1.0; its
// max_iterations defaults to 60, its sweeps costing O(F R^3)).
Result<std::unique_ptr<WindowSolver>> MakeCpSolver(const SolverParams& params);
Result<std::unique_ptr<WindowSolver>> MakeSmoothCpSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_CP_COMPLETION_H_
