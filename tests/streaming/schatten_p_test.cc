#include "streaming/solvers/schatten_p.h"

#include <gtest/gtest.h>

#include "streaming/solvers/registry.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming::solvers {
namespace {

using namespace mend::streaming::testing;

class SchattenFamily : public ::testing::TestWithParam<std::string> {};

TEST_P(SchattenFamily, RecoversLowRankWithLessShrinkageThanNuclearNorm) {
  const Eigen::MatrixXd truth = LowRankWindow(240, 16, 3, 51);
  const Mask mask = RandomMask(240, 16, 0.75, 52);
  const Eigen::MatrixXd x = Hide(truth, mask);
  // Same path and stopping rule; only the penalty differs.
  const SolverParams params = {{"rigid", "0"}, {"lambda_min_ratio", "1e-2"}, {"tolerance", "1e-7"},
                               {"max_iterations", "2000"}};
  auto p = MakeSolver(GetParam(), params);
  auto nuclear = MakeSolver("soft_impute", params);
  ASSERT_TRUE(p.ok() && nuclear.ok());
  auto a = (*p)->Solve(WindowProblem(x, mask));
  auto b = (*nuclear)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(a.ok() && b.ok());
  const double e_p = MissingRelativeError(a->completed_mm, truth, mask);
  const double e_nuclear = MissingRelativeError(b->completed_mm, truth, mask);
  EXPECT_LT(e_p, 5e-3);
  EXPECT_LT(e_p, e_nuclear) << "at a coarse lambda the p < 1 penalty biases the fill less";
}

INSTANTIATE_TEST_SUITE_P(Variants, SchattenFamily, ::testing::Values("schatten_p", "weighted_schatten_p"));

TEST(SchattenP, PEqualOneIsSoftImpute) {
  const Eigen::MatrixXd truth = LowRankWindow(150, 10, 2, 53);
  const Mask mask = CutGaps(150, 10, 4, 30, 54);
  const Eigen::MatrixXd x = Hide(truth, mask);
  auto p1 = MakeSolver("schatten_p", {{"rigid", "0"}, {"p", "1"}});
  auto soft = MakeSolver("soft_impute", {{"rigid", "0"}});
  ASSERT_TRUE(p1.ok() && soft.ok());
  auto a = (*p1)->Solve(WindowProblem(x, mask));
  auto b = (*soft)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_LT((a->completed_mm - b->completed_mm).norm(), 1e-9 * b->completed_mm.norm());
}

TEST(SchattenP, ValidatesP) {
  EXPECT_FALSE(MakeSolver("schatten_p", {{"p", "0"}}).ok());
  EXPECT_FALSE(MakeSolver("schatten_p", {{"p", "1.5"}}).ok());
}

}  // namespace
}  // namespace mend::streaming::solvers
