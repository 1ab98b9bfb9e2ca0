// Linear interpolation baseline ("linear"): every missing coordinate of a
// marker is interpolated linearly in time between the nearest frames where that
// marker was observed (survey Sec. 2.1). Before the first and after the last
// observation the nearest observed value is held; nothing is extrapolated. A
// marker never observed in the window is placed at the centroid of the markers
// seen in the same frame (InterpolateGaps in window_solver.h), since no value
// of its own exists.
//
// Per marker m, gap frames g strictly between observed frames a < b:
//   x_m(g) = x_m(a) + (g - a) / (b - a) * (x_m(b) - x_m(a)).
// Exact for trajectories that are linear in time across a gap. Uses nothing
// but the marker's own trajectory, so it ignores the rest of the body.
//
// Cost O(F * M). No options, no iterations; always kConverged.
#ifndef MEND_STREAMING_SOLVERS_LINEAR_INTERPOLATION_H_
#define MEND_STREAMING_SOLVERS_LINEAR_INTERPOLATION_H_

#include <memory>

#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

class LinearInterpolationSolver final : public WindowSolver {
 public:
  std::string name() const override { return "linear"; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;
};

// Registry factory; takes no parameters (any key is an error).
Result<std::unique_ptr<WindowSolver>> MakeLinearSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_LINEAR_INTERPOLATION_H_
