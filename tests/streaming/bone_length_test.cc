#include "streaming/solvers/bone_length.h"

#include <gtest/gtest.h>

#include "streaming/solvers/registry.h"
#include "tests/streaming/articulated_test_util.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming::solvers {
namespace {

using namespace mend::streaming::testing;

TEST(BoneLength, ProjectionMovesOnlyMissingMarkersAndMeetsLengths) {
  const auto body = ArticulatedBody(50, 1, 4, 71);
  Mask mask = Mask::Constant(50, 4, true);
  for (int f = 10; f < 30; ++f) mask(f, 2) = false;
  Eigen::MatrixXd x = body.x;
  for (int f = 10; f < 30; ++f) x.block(f, 6, 1, 3) += Eigen::RowVector3d(4, -3, 2);  // a slightly wrong fill
  const Mask all = Mask::Constant(50, 4, true);
  const std::vector<Bone> bones = ToBones(EstimateSkeleton(body.x, all));
  const Eigen::MatrixXd before = x;
  const double error_before = MissingMeanError(x, body.x, mask);
  BoneLengthOptions o;
  o.sweeps = 200;
  const double violation = ProjectBoneLengths(bones, mask, o, &x);
  EXPECT_LT(violation, 0.5);
  for (int f = 0; f < 50; ++f)
    for (int m = 0; m < 4; ++m)
      if (mask(f, m)) {
        ASSERT_EQ(x.block(f, 3 * m, 1, 3), before.block(f, 3 * m, 1, 3));
      }
  // Three rigid neighbours pin the marker (up to a mirror image far away):
  // the projection moves a nearly right fill most of the way back.
  EXPECT_LT(MissingMeanError(x, body.x, mask), 0.75 * error_before);
}

TEST(BoneLength, DecoratorImprovesAPoorFillAndReportsIt) {
  const auto body = ArticulatedBody(300, 3, 4, 72);
  const Mask mask = CutGaps(300, 12, 5, 80, 73);
  const Eigen::MatrixXd x = Hide(body.x, mask);
  // A deliberately weak inner model (rank 1) leaves bone-length errors to fix.
  auto plain = MakeSolver("soft_impute", {{"rigid", "0"}, {"max_rank", "1"}});
  auto bones = MakeSolver("soft_impute", {{"rigid", "0"}, {"max_rank", "1"}, {"bones", "1"}});
  ASSERT_TRUE(plain.ok() && bones.ok());
  EXPECT_EQ((*bones)->name(), "bones+soft_impute");
  auto a = (*plain)->Solve(WindowProblem(x, mask));
  auto b = (*bones)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_LT(MissingMeanError(b->completed_mm, body.x, mask), MissingMeanError(a->completed_mm, body.x, mask));
  EXPECT_NE(b->summary.notes.find("bones:"), std::string::npos);
}

TEST(BoneLength, UsesTheProblemSkeletonWhenGiven) {
  const auto body = ArticulatedBody(120, 1, 4, 74);
  Mask mask = Mask::Constant(120, 4, true);
  for (int f = 30; f < 90; ++f) mask(f, 1) = false;
  const Eigen::MatrixXd x = Hide(body.x, mask);
  const std::vector<Bone> skeleton = {{0, 1, 0.0}, {1, 2, 0.0}, {1, 3, 0.0}};
  auto solver = MakeSolver("soft_impute", {{"bones", "1"}});
  ASSERT_TRUE(solver.ok());
  WindowProblem p(x, mask);
  p.skeleton = skeleton;
  auto r = (*solver)->Solve(p);
  ASSERT_TRUE(r.ok());
  EXPECT_NE(r->summary.notes.find("bones: 3"), std::string::npos) << r->summary.notes;
}

}  // namespace
}  // namespace mend::streaming::solvers
