// Soft-impute: nuclear-norm regularized completion along a decreasing lambda
// path with warm starts (Mazumder, Hastie & Tibshirani 2010), the penalized
// form of the SVT problem (survey Eq. 21, soft-thresholding operator Eq. 40).
//
//   min_{mu, L}  1/2 || P_Omega(X - 1 mu^T - L) ||_F^2 + lambda ||L||_*
//
// solved for lambda from sigma_1 down to lambda_min_ratio * sigma_1, each
// lambda warm-started from the previous one (proximal_path.h). The iteration
// is  Z <- 1 mu^T + D_lambda(P_Omega(X) + P_Omega^perp(Z) - 1 mu^T)  with D the
// soft threshold of Eq. 40 applied through the Gram-matrix SVD (spectral.h:
// exact, no randomization; n = 3M is small).
//
// Warm start: WarmStart::completed_mm seeds the gaps and shortens the path to
// its last 3 lambdas (streaming re-anchoring of a shifted window).
// Summary: final_residual = relative change of the last iteration,
// rank = singular values kept at the last lambda.
// Cost: iterations x O(F (3M)^2); a 480 x 123 window ~ 1 ms per iteration.
// Failure: none beyond the WindowSolver contract; kMaxIterations when the
// last lambda did not meet the tolerance within max_iterations.
#ifndef MEND_STREAMING_SOLVERS_SOFT_IMPUTE_H_
#define MEND_STREAMING_SOLVERS_SOFT_IMPUTE_H_

#include <memory>

#include "streaming/solvers/proximal_path.h"
#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct SoftImputeOptions {
  ProximalPathOptions path;  // defaults documented in proximal_path.h
  Status Validate() const { return path.Validate(); }
};

class SoftImputeSolver final : public WindowSolver {
 public:
  explicit SoftImputeSolver(SoftImputeOptions options) : options_(options) {}
  std::string name() const override { return "soft_impute"; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  SoftImputeOptions options_;
};

// Registry factory. Parameters: path_steps, lambda_min_ratio, warm_path_ratio,
// max_iterations_per_step, max_iterations, tolerance, center, max_rank.
Result<std::unique_ptr<WindowSolver>> MakeSoftImputeSolver(const SolverParams& params);

// Reads the ProximalPathOptions keys (shared by the path-based solvers).
void ReadPathParams(ParamReader* reader, ProximalPathOptions* path);

// The starting fill shared by the matrix methods: the warm start's completion
// if given, else linear interpolation (window_solver.h).
Eigen::MatrixXd InitialFill(const WindowProblem& problem);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_SOFT_IMPUTE_H_
