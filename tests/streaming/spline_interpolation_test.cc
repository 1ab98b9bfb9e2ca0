#include "streaming/solvers/spline_interpolation.h"

#include <cmath>

#include <gtest/gtest.h>

namespace mend::streaming::solvers {
namespace {

// Marker 0 follows a cubic in time, marker 1 a straight line (mm).
Eigen::MatrixXd Polynomials(int frames) {
  Eigen::MatrixXd x(frames, 6);
  for (int f = 0; f < frames; ++f) {
    const double t = f / 10.0;
    x.row(f) << 5 + 3 * t - 2 * t * t + 0.4 * t * t * t, -20 + 0.1 * t * t * t, 100 - 7 * t + t * t,
        10 + 4 * t, -5 * t, 300;
  }
  return x;
}

Mask GappyMask(int frames) {
  Mask observed = Mask::Constant(frames, 2, true);
  // Irregular gaps, so the knots are unevenly spaced.
  for (int f = 4; f < 9; ++f) observed(f, 0) = false;
  for (int f = 20; f < 41; ++f) observed(f, 0) = false;
  observed(50, 0) = false;
  for (int f = 3; f < 30; ++f) observed(f, 1) = false;
  for (int f = 44; f < 47; ++f) observed(f, 1) = false;
  return observed;
}

TEST(SplineInterpolation, NotAKnotIsExactOnACubic) {
  const Eigen::MatrixXd truth = Polynomials(60);
  const Mask observed = GappyMask(60);
  SplineInterpolationSolver solver{SplineOptions{}};
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const double scale = truth.cwiseAbs().maxCoeff();
  EXPECT_LT((r->completed_mm - truth).cwiseAbs().maxCoeff(), 1e-10 * scale);
}

TEST(SplineInterpolation, NaturalIsExactOnALineButNotOnACubic) {
  const Eigen::MatrixXd truth = Polynomials(60);
  const Mask observed = GappyMask(60);
  SplineOptions options;
  options.end_condition = SplineOptions::EndCondition::kNatural;
  SplineInterpolationSolver solver(options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  const Eigen::MatrixXd err = (r->completed_mm - truth).cwiseAbs();
  EXPECT_LT(err.middleCols(3, 3).maxCoeff(), 1e-9);  // the line
  EXPECT_GT(err.middleCols(0, 3).maxCoeff(), 1e-5);  // the cubic: natural ends bend it
}

TEST(SplineInterpolation, HoldsAtEndsInsteadOfExtrapolating) {
  const Eigen::MatrixXd truth = Polynomials(60);
  Mask observed = Mask::Constant(60, 2, true);
  for (int f = 0; f < 10; ++f) observed(f, 0) = false;
  for (int f = 25; f < 30; ++f) observed(f, 0) = false;
  for (int f = 48; f < 60; ++f) observed(f, 0) = false;
  SplineInterpolationSolver solver{SplineOptions{}};
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  for (int f = 0; f < 10; ++f) EXPECT_EQ(r->completed_mm.block(f, 0, 1, 3), truth.block(10, 0, 1, 3));
  for (int f = 48; f < 60; ++f) EXPECT_EQ(r->completed_mm.block(f, 0, 1, 3), truth.block(47, 0, 1, 3));
  // The interior gap is still exact.
  EXPECT_LT((r->completed_mm.block(25, 0, 5, 3) - truth.block(25, 0, 5, 3)).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(SplineInterpolation, ThreeKnotsGiveTheParabola) {
  Eigen::VectorXd t(3);
  t << 0, 3, 10;
  Eigen::MatrixXd y(3, 1);
  auto p = [](double s) { return 2 - s + 0.5 * s * s; };
  for (int i = 0; i < 3; ++i) y(i, 0) = p(t(i));
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(11, 1);
  SplineFillBetweenKnots(t, y, SplineOptions::EndCondition::kNotAKnot, &out);
  for (int g : {1, 2, 4, 5, 6, 7, 8, 9}) EXPECT_NEAR(out(g, 0), p(g), 1e-12) << g;
}

TEST(SplineInterpolation, FactoryParsesEndCondition) {
  EXPECT_TRUE(MakeSplineSolver({{"end", "natural"}}).ok());
  EXPECT_TRUE(MakeSplineSolver({}).ok());
  Result<std::unique_ptr<WindowSolver>> bad = MakeSplineSolver({{"end", "clamped"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("clamped"), std::string::npos);
}

}  // namespace
}  // namespace mend::streaming::solvers
