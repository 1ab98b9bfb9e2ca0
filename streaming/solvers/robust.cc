#include "streaming/solvers/robust.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "streaming/solvers/soft_impute.h"

namespace mend::streaming::solvers {

Status RobustOptions::Validate() const {
  if (!std::isfinite(admm.outlier_threshold_mm)) {
    return Status::InvalidArgument("outlier_threshold_mm must be finite for the robust solver");
  }
  if (!(detection_lambda_ratio > 0) || detection_lambda_ratio >= 1) {
    return Status::InvalidArgument("detection_lambda_ratio must be in (0, 1)");
  }
  if (!(detection_smoothness >= 0)) return Status::InvalidArgument("detection_smoothness must be >= 0");
  return admm.Validate();
}

Status RobustSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const Mask& observed = problem.observed;
  // Stage 1: detection with E on and a coarse final lambda, so the low-rank
  // part cannot bend to fit a spike or a swap.
  SmoothLowRankOptions detect = options_.admm;
  detect.lambda_min_ratio = std::max(options_.detection_lambda_ratio, detect.lambda_min_ratio);
  detect.smoothness = options_.detection_smoothness;
  SmoothLowRankResult d = SolveSmoothLowRank(problem.positions_mm, observed, InitialFill(problem), detect);
  Mask outliers = d.outliers.size() ? d.outliers : Mask::Constant(problem.frame_count(), problem.marker_count(), false);
  const long outlier_count = static_cast<long>(outliers.count());
  // Stage 2: the ordinary smooth low-rank completion with the outliers
  // treated as missing (E off), started from the detection fit.
  SmoothLowRankOptions refine = options_.admm;
  refine.outlier_threshold_mm = std::numeric_limits<double>::infinity();
  const Mask kept = observed && !outliers;
  Eigen::MatrixXd start = d.completed;
  if (!start.allFinite()) start = InitialFill(problem);
  SmoothLowRankResult r = SolveSmoothLowRank(problem.positions_mm, kept, start, refine);
  out->completed_mm = std::move(r.completed);
  out->summary.iterations = d.iterations + r.iterations;
  out->summary.final_residual = r.final_residual;
  out->summary.rank = r.rank;
  out->summary.termination = r.converged ? Termination::kConverged : Termination::kMaxIterations;
  if (options_.override_observed) {
    out->summary.overridden = std::move(outliers);
    out->summary.notes = std::to_string(outlier_count) + " observed marker-frames overridden as outliers";
  } else {
    out->summary.notes = std::to_string(outlier_count) +
                         " observed marker-frames look like outliers (kept; override_observed=1 replaces them)";
  }
  return Status::Ok();
}

Result<std::unique_ptr<WindowSolver>> MakeRobustSolver(const SolverParams& params) {
  RobustOptions o;
  ParamReader reader("robust", params);
  reader.Read("outlier_threshold_mm", &o.admm.outlier_threshold_mm);
  reader.Read("outlier_mad_factor", &o.admm.outlier_mad_factor);
  reader.Read("override_observed", &o.override_observed);
  reader.Read("detection_lambda_ratio", &o.detection_lambda_ratio);
  reader.Read("detection_smoothness", &o.detection_smoothness);
  reader.Read("smoothness", &o.admm.smoothness);
  reader.Read("p", &o.admm.p);
  reader.Read("rho", &o.admm.rho);
  reader.Read("path_steps", &o.admm.path_steps);
  reader.Read("lambda_min_ratio", &o.admm.lambda_min_ratio);
  reader.Read("max_iterations", &o.admm.max_iterations);
  reader.Read("tolerance", &o.admm.tolerance);
  if (Status s = reader.Finish(); !s.ok()) return s;
  if (Status s = o.Validate(); !s.ok()) return Status::InvalidArgument("robust: " + s.message());
  return std::unique_ptr<WindowSolver>(new RobustSolver(o));
}

}  // namespace mend::streaming::solvers
