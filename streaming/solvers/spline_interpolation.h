// Cubic spline interpolation baseline ("spline"): each marker coordinate is
// interpolated by ONE cubic spline through ALL frames where the marker was
// observed in the window (a global spline, not a piecewise local fit), and
// evaluated at the missing frames between the first and the last observation
// (survey Sec. 2.1). Before the first and after the last observation the
// nearest observed value is held: the spline's end polynomials are never
// extrapolated (they diverge within a few frames). A marker never observed is
// placed at the centroid of the markers seen in the same frame, as in "linear".
//
// With knots t_0 < ... < t_{n-1} (observed frames), values y_i, h_i = t_{i+1} - t_i
// and second derivatives M_i, the spline on [t_i, t_{i+1}] is
//   S(t) = A y_i + B y_{i+1} + ((A^3 - A) M_i + (B^3 - B) M_{i+1}) h_i^2 / 6,
//   A = (t_{i+1} - t) / h_i, B = 1 - A,
// and C2 continuity gives, for i = 1 .. n-2,
//   h_{i-1} M_{i-1} + 2 (h_{i-1} + h_i) M_i + h_i M_{i+1} = 6 ((y_{i+1}-y_i)/h_i - (y_i-y_{i-1})/h_{i-1}).
// End conditions (SplineOptions::end_condition):
//   kNotAKnot (default): the third derivative is continuous at t_1 and t_{n-2}
//     (the first two and the last two pieces are one cubic each), as in
//     MATLAB's spline()/interp1(...,'spline'), the usual mocap baseline. It
//     reproduces any cubic exactly. With 3 knots it is the interpolating
//     parabola.
//   kNatural: M_0 = M_{n-1} = 0. Reproduces straight lines only.
// With 2 knots the spline is the straight line, with 1 the held value.
//
// Cost: one tridiagonal solve (Thomas algorithm, O(n)) per marker with a gap,
// shared by its x y z; O(F * M) in all. The system is strictly diagonally
// dominant for any knot spacing, so the solve is stable. Always kConverged.
#ifndef MEND_STREAMING_SOLVERS_SPLINE_INTERPOLATION_H_
#define MEND_STREAMING_SOLVERS_SPLINE_INTERPOLATION_H_

#include <memory>
#include <string>

#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct SplineOptions {
  enum class EndCondition { kNotAKnot, kNatural };
  EndCondition end_condition = EndCondition::kNotAKnot;  // param end=not_a_knot|natural
  Status Validate() const { return Status::Ok(); }
};

class SplineInterpolationSolver final : public WindowSolver {
 public:
  explicit SplineInterpolationSolver(const SplineOptions& options) : options_(options) {}
  std::string name() const override { return "spline"; }
  const SplineOptions& options() const { return options_; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  SplineOptions options_;
};

// Interpolates values y (n x k, k series sharing the knots t, strictly
// increasing, n >= 1) at every integer frame strictly inside each knot
// interval, writing row t into *out (which must have at least t_{n-1}+1 rows
// and k columns). Rows at knots and outside [t_0, t_{n-1}] are not touched.
// Exposed for tests.
void SplineFillBetweenKnots(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                            SplineOptions::EndCondition end, Eigen::MatrixXd* out);

// Registry factory. Parameters: end=not_a_knot|natural.
Result<std::unique_ptr<WindowSolver>> MakeSplineSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_SPLINE_INTERPOLATION_H_
