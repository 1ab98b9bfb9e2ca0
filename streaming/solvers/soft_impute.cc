#include "streaming/solvers/soft_impute.h"

#include <algorithm>

namespace mend::streaming::solvers {

Eigen::MatrixXd InitialFill(const WindowProblem& problem) {
  if (problem.warm_start != nullptr && problem.warm_start->completed_mm.size() != 0) {
    Eigen::MatrixXd z = problem.warm_start->completed_mm;
    RestoreObserved(problem.positions_mm, problem.observed, &z);
    return z;
  }
  return InterpolateGaps(problem.positions_mm, problem.observed);
}

void ReadPathParams(ParamReader* reader, ProximalPathOptions* path) {
  reader->Read("path_steps", &path->path_steps);
  reader->Read("lambda_min_ratio", &path->lambda_min_ratio);
  reader->Read("warm_path_ratio", &path->warm_path_ratio);
  reader->Read("max_iterations_per_step", &path->max_iterations_per_step);
  reader->Read("max_iterations", &path->max_iterations);
  reader->Read("tolerance", &path->tolerance);
  reader->Read("center", &path->center_columns);
  reader->Read("max_rank", &path->max_rank);
  reader->Read("accelerate", &path->accelerate);
}

Status SoftImputeSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const bool warm = problem.warm_start != nullptr && problem.warm_start->completed_mm.size() != 0;
  const ShrinkFactory soft = [](double lambda, const Eigen::VectorXd&) -> SpectralMap {
    return [lambda](double s, int) { return std::max(s - lambda, 0.0); };
  };
  ProximalPathResult r = RunProximalPath(problem.positions_mm, problem.observed, InitialFill(problem), warm,
                                         options_.path, soft);
  out->completed_mm = std::move(r.completed);
  FillSummaryFromPath(r, &out->summary);
  out->summary.notes = "final lambda " + std::to_string(r.final_lambda);
  return Status::Ok();
}

Result<std::unique_ptr<WindowSolver>> MakeSoftImputeSolver(const SolverParams& params) {
  SoftImputeOptions o;
  ParamReader reader("soft_impute", params);
  ReadPathParams(&reader, &o.path);
  if (Status s = reader.Finish(); !s.ok()) return s;
  if (Status s = o.Validate(); !s.ok()) return Status::InvalidArgument("soft_impute: " + s.message());
  return std::unique_ptr<WindowSolver>(new SoftImputeSolver(o));
}

}  // namespace mend::streaming::solvers
