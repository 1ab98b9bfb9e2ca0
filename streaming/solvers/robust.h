// Robust completion M = X + E with a sparse error (survey Eq. 23 with the
// smoothness prior of Eq. 13):
//
//   min_{L, E}  lambda ||L||_* + 1/2 ||P_Omega(M - L - E)||_F^2
//               + beta/2 ||D L||_F^2 + tau_E^2/2 #{(f,m) in Omega : E_{f,m} != 0}
//
// (the l1 term of Eq. 23 in its l0 form: an outlier is removed whole, see
// smooth_low_rank.h), solved by the ADMM of smooth_low_rank.h with E on, in
// two stages:
//   1. detection: the problem above with a coarser final lambda
//      (detection_lambda_ratio * sigma_1) and a strong smoothness weight
//      (detection_smoothness), so the model is too stiff in space and time
//      to bend around a spike or a swap and E takes them; tau_E per marker
//      is max(outlier_threshold_mm, 6 robust sigmas of its residuals);
//   2. refinement: E off, the marker-frames with E != 0 treated as missing,
//      the usual fine lambda path, started from the detection fit.
// E is group-sparse per
// marker-frame: a spike (one bad frame) or a swapped pair of labels (two
// markers exchanging positions for a stretch) corrupts all three coordinates
// of a marker at once and leaves a residual far above tau_E against the
// low-rank, smooth model of the rest; ordinary skin motion and noise stay
// below it.
//
// Observed entries: the marker-frames with E != 0 are outliers. With
// override_observed = false (default) they are left as observed in the
// output (they only stop pulling the model, so the gaps are filled as if they
// were missing), summary.overridden is empty and notes give the count.
// With override_observed = true (the only solver that may do this, and only
// when asked), the outliers are replaced by the model's value and listed in
// summary.overridden (F x M); WindowSolver::Solve restores every other
// observed entry bit for bit.
// Cost: as smooth_low_rank, plus O(F M) per iteration for the shrinkage.
#ifndef MEND_STREAMING_SOLVERS_ROBUST_H_
#define MEND_STREAMING_SOLVERS_ROBUST_H_

#include <memory>

#include "streaming/solvers/registry.h"
#include "streaming/solvers/smooth_low_rank.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct RobustOptions {
  SmoothLowRankOptions admm = [] {
    SmoothLowRankOptions o;
    o.outlier_threshold_mm = 40.0;  // tau_E: residual beyond which an observation is an outlier
    o.outlier_mad_factor = 6.0;     // ... and beyond 6 robust standard deviations of the marker's residuals
    return o;
  }();
  bool override_observed = false;   // replace detected outliers (see above)
  double detection_lambda_ratio = 0.01;  // final lambda / sigma_1 of the detection stage, in (0, 1)
  double detection_smoothness = 20.0;    // beta of the detection stage (>= 0)
  Status Validate() const;
};

class RobustSolver final : public WindowSolver {
 public:
  explicit RobustSolver(RobustOptions options) : options_(options) {}
  std::string name() const override { return "robust"; }
  bool may_override_observed() const override { return options_.override_observed; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  RobustOptions options_;
};

// Parameters: outlier_threshold_mm, outlier_mad_factor, override_observed, and the keys of
// detection_lambda_ratio, detection_smoothness, smooth_low_rank (smoothness, rho, path_steps, lambda_min_ratio,
// max_iterations, tolerance).
Result<std::unique_ptr<WindowSolver>> MakeRobustSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_ROBUST_H_
