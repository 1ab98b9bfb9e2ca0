#include "streaming/solvers/spline_interpolation.h"

#include <vector>

namespace mend::streaming::solvers {

namespace {

// Second derivatives M (n x k) of the spline through (t, y).
Eigen::MatrixXd SecondDerivatives(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                                  SplineOptions::EndCondition end) {
  const Eigen::Index n = t.size();
  const Eigen::Index k = y.cols();
  Eigen::MatrixXd m = Eigen::MatrixXd::Zero(n, k);
  if (n < 3) return m;
  Eigen::VectorXd h = t.tail(n - 1) - t.head(n - 1);
  Eigen::MatrixXd slope(n - 1, k);
  for (Eigen::Index i = 0; i + 1 < n; ++i) slope.row(i) = (y.row(i + 1) - y.row(i)) / h(i);
  const bool not_a_knot = end == SplineOptions::EndCondition::kNotAKnot;
  if (n == 3 && not_a_knot) {
    // Both conditions make the two pieces one polynomial: the parabola through
    // the three points, whose second derivative is constant.
    const Eigen::RowVectorXd c = 2.0 * (slope.row(1) - slope.row(0)) / (h(0) + h(1));
    for (Eigen::Index i = 0; i < 3; ++i) m.row(i) = c;
    return m;
  }
  // Unknowns M_1 .. M_{n-2}: tridiagonal (sub a, diag b, super c, rhs r).
  const Eigen::Index u = n - 2;
  Eigen::VectorXd a(u), b(u), c(u);
  Eigen::MatrixXd r(u, k);
  for (Eigen::Index j = 0; j < u; ++j) {
    const Eigen::Index i = j + 1;
    a(j) = h(i - 1);
    b(j) = 2.0 * (h(i - 1) + h(i));
    c(j) = h(i);
    r.row(j) = 6.0 * (slope.row(i) - slope.row(i - 1));
  }
  if (not_a_knot) {
    // Substitute M_0 = ((h0+h1) M_1 - h0 M_2) / h1 into the first row and the
    // mirror expression for M_{n-1} into the last (n >= 4 here).
    const double h0 = h(0), h1 = h(1);
    b(0) += h0 * (h0 + h1) / h1;
    c(0) -= h0 * h0 / h1;
    const double hp = h(n - 3), hl = h(n - 2);
    b(u - 1) += hl * (hp + hl) / hp;
    a(u - 1) -= hl * hl / hp;
  }
  // Thomas algorithm (stable: the system is strictly diagonally dominant).
  for (Eigen::Index j = 1; j < u; ++j) {
    const double w = a(j) / b(j - 1);
    b(j) -= w * c(j - 1);
    r.row(j) -= w * r.row(j - 1);
  }
  Eigen::MatrixXd inner(u, k);
  inner.row(u - 1) = r.row(u - 1) / b(u - 1);
  for (Eigen::Index j = u - 2; j >= 0; --j) inner.row(j) = (r.row(j) - c(j) * inner.row(j + 1)) / b(j);
  m.middleRows(1, u) = inner;
  if (not_a_knot) {
    m.row(0) = ((h(0) + h(1)) * m.row(1) - h(0) * m.row(2)) / h(1);
    const double hp = h(n - 3), hl = h(n - 2);
    m.row(n - 1) = ((hp + hl) * m.row(n - 2) - hl * m.row(n - 3)) / hp;
  }
  return m;
}

}  // namespace

void SplineFillBetweenKnots(const Eigen::VectorXd& t, const Eigen::MatrixXd& y,
                            SplineOptions::EndCondition end, Eigen::MatrixXd* out) {
  const Eigen::Index n = t.size();
  if (n < 2) return;
  const Eigen::MatrixXd m = SecondDerivatives(t, y, end);
  for (Eigen::Index i = 0; i + 1 < n; ++i) {
    const double h = t(i + 1) - t(i);
    for (long g = static_cast<long>(t(i)) + 1; g < static_cast<long>(t(i + 1)); ++g) {
      const double a = (t(i + 1) - static_cast<double>(g)) / h;
      const double b = 1.0 - a;
      out->row(g) = a * y.row(i) + b * y.row(i + 1) +
                    ((a * a * a - a) * m.row(i) + (b * b * b - b) * m.row(i + 1)) * (h * h / 6.0);
    }
  }
}

Status SplineInterpolationSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const Eigen::MatrixXd& x = problem.positions_mm;
  const Mask& observed = problem.observed;
  // Linear interpolation supplies the held ends and never-observed markers;
  // the spline then overwrites the interior of every gap.
  out->completed_mm = InterpolateGaps(x, observed);
  const int frames = problem.frame_count();
  std::vector<int> knots;
  for (int m = 0; m < problem.marker_count(); ++m) {
    knots.clear();
    for (int f = 0; f < frames; ++f) {
      if (observed(f, m)) knots.push_back(f);
    }
    if (knots.size() < 3 || static_cast<int>(knots.size()) == frames) continue;
    if (knots.back() - knots.front() + 1 == static_cast<int>(knots.size())) continue;  // no interior gap
    Eigen::VectorXd t(knots.size());
    Eigen::MatrixXd y(knots.size(), 3);
    for (size_t i = 0; i < knots.size(); ++i) {
      t(i) = knots[i];
      y.row(i) = x.block(knots[i], 3 * m, 1, 3);
    }
    Eigen::MatrixXd column(frames, 3);
    column = out->completed_mm.middleCols(3 * m, 3);
    SplineFillBetweenKnots(t, y, options_.end_condition, &column);
    out->completed_mm.middleCols(3 * m, 3) = column;
  }
  out->summary.termination = Termination::kConverged;
  out->summary.iterations = 1;
  out->summary.notes = options_.end_condition == SplineOptions::EndCondition::kNotAKnot ? "not-a-knot" : "natural";
  return Status::Ok();
}

Result<std::unique_ptr<WindowSolver>> MakeSplineSolver(const SolverParams& params) {
  ParamReader reader("spline", params);
  std::string end = "not_a_knot";
  reader.Read("end", &end);
  if (Status s = reader.Finish(); !s.ok()) return s;
  SplineOptions options;
  if (end == "not_a_knot") {
    options.end_condition = SplineOptions::EndCondition::kNotAKnot;
  } else if (end == "natural") {
    options.end_condition = SplineOptions::EndCondition::kNatural;
  } else {
    return Status::InvalidArgument("spline: end=" + end + " is not one of not_a_knot, natural");
  }
  if (Status s = options.Validate(); !s.ok()) return s;
  return std::unique_ptr<WindowSolver>(std::make_unique<SplineInterpolationSolver>(options));
}

}  // namespace mend::streaming::solvers
