#include "streaming/solvers/linear_interpolation.h"

#include <gtest/gtest.h>

#include "streaming/solvers/registry.h"

namespace mend::streaming::solvers {
namespace {

// Two markers moving on straight lines (mm, per frame).
Eigen::MatrixXd Lines(int frames) {
  Eigen::MatrixXd x(frames, 6);
  for (int f = 0; f < frames; ++f) {
    x.row(f) << 10 + 2.5 * f, -3 + 0.5 * f, 1000 - 1.25 * f, -400 + 7 * f, 20, 3 * f;
  }
  return x;
}

TEST(LinearInterpolation, ExactOnStraightLineAcrossGaps) {
  const Eigen::MatrixXd truth = Lines(50);
  Mask observed = Mask::Constant(50, 2, true);
  for (int f = 5; f < 20; ++f) observed(f, 0) = false;
  for (int f = 30; f < 31; ++f) observed(f, 0) = false;
  for (int f = 12; f < 40; ++f) observed(f, 1) = false;
  Eigen::MatrixXd input = truth;
  for (int f = 0; f < 50; ++f) {
    for (int m = 0; m < 2; ++m) {
      if (!observed(f, m)) input.block(f, 3 * m, 1, 3).setConstant(-1e9);  // garbage under the mask
    }
  }
  LinearInterpolationSolver solver;
  Result<WindowSolution> r = solver.Solve(WindowProblem(input, observed));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->summary.termination, Termination::kConverged);
  EXPECT_LT((r->completed_mm - truth).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(LinearInterpolation, HoldsNearestValueBeforeFirstAndAfterLastObservation) {
  const Eigen::MatrixXd truth = Lines(40);
  Mask observed = Mask::Constant(40, 2, true);
  for (int f = 0; f < 7; ++f) observed(f, 0) = false;
  for (int f = 33; f < 40; ++f) observed(f, 1) = false;
  LinearInterpolationSolver solver;
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  for (int f = 0; f < 7; ++f) {
    EXPECT_EQ(r->completed_mm.block(f, 0, 1, 3), truth.block(7, 0, 1, 3)) << "frame " << f;
  }
  for (int f = 33; f < 40; ++f) {
    EXPECT_EQ(r->completed_mm.block(f, 3, 1, 3), truth.block(32, 3, 1, 3)) << "frame " << f;
  }
}

TEST(LinearInterpolation, FactoryRejectsUnknownParameter) {
  EXPECT_TRUE(MakeLinearSolver({}).ok());
  Result<std::unique_ptr<WindowSolver>> bad = MakeLinearSolver({{"lambda", "1"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("lambda"), std::string::npos);
}

}  // namespace
}  // namespace mend::streaming::solvers
