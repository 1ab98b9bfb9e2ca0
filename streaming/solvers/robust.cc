#include "streaming/solvers/robust.h"

#include <cmath>

#include "streaming/solvers/soft_impute.h"

namespace mend::streaming::solvers {

Status RobustOptions::Validate() const {
  if (!std::isfinite(admm.outlier_threshold_mm)) {
    return Status::InvalidArgument("outlier_threshold_mm must be finite for the robust solver");
  }
  return admm.Validate();
}

Status RobustSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  SmoothLowRankResult r = SolveSmoothLowRank(problem.positions_mm, problem.observed, InitialFill(problem), options_.admm);
  out->completed_mm = std::move(r.completed);
  out->summary.iterations = r.iterations;
  out->summary.final_residual = r.final_residual;
  out->summary.rank = r.rank;
  out->summary.termination = r.converged ? Termination::kConverged : Termination::kMaxIterations;
  const long outliers = r.outliers.size() ? static_cast<long>(r.outliers.count()) : 0;
  if (options_.override_observed) {
    out->summary.overridden = r.outliers.size() ? r.outliers : Mask::Constant(problem.frame_count(), problem.marker_count(), false);
    out->summary.notes = std::to_string(outliers) + " observed marker-frames overridden as outliers";
  } else {
    out->summary.notes = std::to_string(outliers) + " observed marker-frames look like outliers (kept; override_observed=1 replaces them)";
  }
  return Status::Ok();
}

Result<std::unique_ptr<WindowSolver>> MakeRobustSolver(const SolverParams& params) {
  RobustOptions o;
  ParamReader reader("robust", params);
  reader.Read("outlier_threshold_mm", &o.admm.outlier_threshold_mm);
  reader.Read("override_observed", &o.override_observed);
  reader.Read("smoothness", &o.admm.smoothness);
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
