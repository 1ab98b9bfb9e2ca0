#include "streaming/solvers/smooth_low_rank.h"

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include "streaming/solvers/registry.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming::solvers {
namespace {

using namespace mend::streaming::testing;

TEST(SmoothnessSystem, MatchesDenseSolve) {
  const int n = 40;
  Eigen::VectorXd h = Eigen::VectorXd::Ones(n);
  for (int i = 10; i < 25; ++i) h(i) = 0;
  const double beta = 3.0, rho = 0.7;
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(n, n);
  d(0, 0) = -1;
  d(0, 1) = 1;
  for (int i = 1; i + 1 < n; ++i) d(i, i - 1) = 1, d(i, i) = -2, d(i, i + 1) = 1;
  d(n - 1, n - 2) = 1;
  d(n - 1, n - 1) = -1;
  const Eigen::MatrixXd a = Eigen::MatrixXd(h.asDiagonal()) + beta * d.transpose() * d +
                            rho * Eigen::MatrixXd::Identity(n, n);
  std::srand(2);
  const Eigen::MatrixXd b = Eigen::MatrixXd::Random(n, 3);
  SmoothnessSystem system(h, beta, rho);
  ASSERT_TRUE(system.ok());
  Eigen::MatrixXd y = b;
  system.Solve(y);
  EXPECT_LT((a * y - b).norm(), 1e-10 * b.norm());
}

TEST(SmoothLowRank, RecoversSmoothLowRankGaps) {
  const Eigen::MatrixXd truth = LowRankWindow(300, 12, 3, 21);
  const Mask mask = CutGaps(300, 12, 6, 50, 22);
  auto solver = MakeSolver("smooth_low_rank", {{"rigid", "0"}, {"lambda_min_ratio", "1e-5"}, {"tolerance", "1e-7"},
                                               {"max_iterations", "3000"}, {"smoothness", "0.5"}});
  ASSERT_TRUE(solver.ok()) << solver.status().ToString();
  const Eigen::MatrixXd x = Hide(truth, mask);
  auto r = (*solver)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(r.ok());
  EXPECT_LT(MissingRelativeError(r->completed_mm, truth, mask), 5e-2);
  EXPECT_LT(MissingMeanError(r->completed_mm, truth, mask),
            0.05 * MissingMeanError(InterpolateGaps(x, mask), truth, mask));
}

TEST(SmoothLowRank, SmoothnessPullsANoisyFillTowardTheTruth) {
  // Noise on the observations: the smoothness term filters it in the fill.
  const Eigen::MatrixXd truth = LowRankWindow(300, 10, 3, 23);
  const Mask mask = CutGaps(300, 10, 5, 40, 24);
  Eigen::MatrixXd noisy = truth;
  std::mt19937_64 rng(25);
  std::normal_distribution<double> normal(0.0, 3.0);
  for (int i = 0; i < noisy.size(); ++i) noisy(i) += normal(rng);
  const Eigen::MatrixXd x = Hide(noisy, mask);
  auto rough = MakeSolver("smooth_low_rank", {{"rigid", "0"}, {"p", "1"}, {"smoothness", "0"}});
  auto smooth = MakeSolver("smooth_low_rank", {{"rigid", "0"}, {"p", "1"}, {"smoothness", "20"}});
  ASSERT_TRUE(rough.ok() && smooth.ok());
  auto a = (*rough)->Solve(WindowProblem(x, mask));
  auto b = (*smooth)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_LT(MissingMeanError(b->completed_mm, truth, mask), MissingMeanError(a->completed_mm, truth, mask));
}

}  // namespace
}  // namespace mend::streaming::solvers
