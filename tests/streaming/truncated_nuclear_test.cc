#include "streaming/solvers/truncated_nuclear.h"

#include <gtest/gtest.h>

#include "streaming/solvers/registry.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming::solvers {
namespace {

using namespace mend::streaming::testing;

TEST(TruncatedNuclear, RecoversLowRankWithKnownRank) {
  const Eigen::MatrixXd truth = LowRankWindow(240, 16, 3, 41);
  const Mask mask = CutGaps(240, 16, 8, 40, 42);
  auto solver = MakeSolver("truncated_nuclear", {{"rigid", "0"}, {"rank", "3"}, {"tolerance", "1e-7"},
                                                 {"outer_iterations", "8"}, {"max_inner_iterations", "600"}});
  ASSERT_TRUE(solver.ok()) << solver.status().ToString();
  const Eigen::MatrixXd x = Hide(truth, mask);
  auto r = (*solver)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->summary.rank, 3);
  EXPECT_LT(MissingRelativeError(r->completed_mm, truth, mask), 1e-2);
}

TEST(TruncatedNuclear, RankFromEnergyAndCapReported) {
  const Eigen::MatrixXd truth = LowRankWindow(200, 10, 2, 43);
  const Mask mask = CutGaps(200, 10, 4, 30, 44);
  auto solver = MakeSolver("truncated_nuclear", {{"rigid", "0"}, {"rank", "0"}, {"max_inner_iterations", "2"},
                                                 {"outer_iterations", "1"}, {"tolerance", "1e-12"}});
  ASSERT_TRUE(solver.ok());
  const Eigen::MatrixXd x = Hide(truth, mask);
  auto r = (*solver)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(r.ok());
  EXPECT_GE(r->summary.rank, 1);
  EXPECT_EQ(r->summary.termination, Termination::kMaxIterations);
  EXPECT_TRUE(r->completed_mm.allFinite());
}

TEST(TruncatedNuclear, ValidatesOptions) {
  EXPECT_FALSE(MakeSolver("truncated_nuclear", {{"energy", "1.5"}}).ok());
  EXPECT_FALSE(MakeSolver("truncated_nuclear", {{"rank", "-1"}}).ok());
}

}  // namespace
}  // namespace mend::streaming::solvers
