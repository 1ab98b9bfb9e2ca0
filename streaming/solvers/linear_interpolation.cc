#include "streaming/solvers/linear_interpolation.h"

namespace mend::streaming::solvers {

Status LinearInterpolationSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  out->completed_mm = InterpolateGaps(problem.positions_mm, problem.observed);
  out->summary.termination = Termination::kConverged;
  out->summary.iterations = 1;
  return Status::Ok();
}

Result<std::unique_ptr<WindowSolver>> MakeLinearSolver(const SolverParams& params) {
  ParamReader reader("linear", params);
  if (Status s = reader.Finish(); !s.ok()) return s;
  return std::unique_ptr<WindowSolver>(std::make_unique<LinearInterpolationSolver>());
}

}  // namespace mend::streaming::solvers
