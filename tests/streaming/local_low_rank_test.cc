#include "streaming/solvers/local_low_rank.h"

#include <tuple>

#include <gtest/gtest.h>

#include "streaming/solvers/registry.h"
#include "tests/streaming/articulated_test_util.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming::solvers {
namespace {

using namespace mend::streaming::testing;

TEST(LocalLowRank, RecoversExactLowRankLikeTheGlobalModel) {
  const Eigen::MatrixXd truth = LowRankWindow(240, 14, 3, 91);
  const Mask mask = CutGaps(240, 14, 6, 40, 92);
  auto solver = MakeSolver("local_low_rank", {{"local_rigid", "0"}, {"lambda_min_ratio", "1e-6"},
                                              {"tolerance", "1e-9"}, {"max_iterations", "3000"},
                                              {"rigidity_scale_mm", "1e9"}});
  ASSERT_TRUE(solver.ok()) << solver.status().ToString();
  const Eigen::MatrixXd x = Hide(truth, mask);
  auto r = (*solver)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(r.ok());
  EXPECT_LT(MissingRelativeError(r->completed_mm, truth, mask), 1e-3);
}

TEST(LocalLowRank, BeatsTheGlobalModelOnAnArticulatedBody) {
  // Independent rigid segments: the whole body is not low rank, each segment
  // in its own frame is (rank 0 after alignment). One gap per segment, so
  // three rigid partners always pin the frame.
  const auto body = ArticulatedBody(300, 4, 4, 93);
  Mask mask = Mask::Constant(300, 16, true);
  for (const auto& [marker, first, last] : {std::tuple{0, 20, 110}, {5, 100, 190}, {10, 150, 240}, {15, 30, 200}}) {
    for (int f = first; f < last; ++f) mask(f, marker) = false;
  }
  const Eigen::MatrixXd x = Hide(body.x, mask);
  auto local = MakeSolver("local_low_rank");
  auto global = MakeSolver("soft_impute");
  ASSERT_TRUE(local.ok() && global.ok());
  auto a = (*local)->Solve(WindowProblem(x, mask));
  auto b = (*global)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(a.ok() && b.ok());
  const double e_local = MissingMeanError(a->completed_mm, body.x, mask);
  const double e_global = MissingMeanError(b->completed_mm, body.x, mask);
  EXPECT_LT(e_local, 0.5 * e_global) << "local " << e_local << " global " << e_global;
  EXPECT_NE(a->summary.notes.find("groups"), std::string::npos);
  // Framed on the rigid partners alone, each segment is exactly rigid.
  auto partners = MakeSolver("local_low_rank", {{"align_on_partners", "1"}});
  ASSERT_TRUE(partners.ok());
  auto c = (*partners)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(c.ok());
  EXPECT_LT(MissingMeanError(c->completed_mm, body.x, mask), 2.0);
}

TEST(LocalLowRank, GroupsManyTargetsIntoAtMostMaxGroups) {
  const auto body = ArticulatedBody(200, 3, 4, 95);
  Mask mask = Mask::Constant(200, 12, true);
  // Every marker has a gap; within a segment the gaps do not overlap.
  for (int m = 0; m < 12; ++m)
    for (int f = 40 * (m % 4) + 5; f < 40 * (m % 4) + 35; ++f) mask(f, m) = false;
  auto solver = MakeSolver("local_low_rank", {{"max_groups", "3"}});
  auto global = MakeSolver("soft_impute");
  ASSERT_TRUE(solver.ok() && global.ok());
  const Eigen::MatrixXd x = Hide(body.x, mask);
  auto r = (*solver)->Solve(WindowProblem(x, mask));
  auto g = (*global)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(r.ok() && g.ok());
  EXPECT_EQ(r->summary.notes.rfind("3 groups", 0), 0u) << r->summary.notes;
  EXPECT_LT(MissingMeanError(r->completed_mm, body.x, mask), MissingMeanError(g->completed_mm, body.x, mask));
}

}  // namespace
}  // namespace mend::streaming::solvers
