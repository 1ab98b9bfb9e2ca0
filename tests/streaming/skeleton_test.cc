#include "streaming/skeleton.h"

#include <gtest/gtest.h>

#include "tests/streaming/articulated_test_util.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming {
namespace {

using testing::ArticulatedBody;

TEST(Skeleton, FindsRigidPairsWithinSegmentsOnly) {
  const auto body = ArticulatedBody(400, 3, 4, 61);
  const Mask all = Mask::Constant(400, 12, true);
  const std::vector<EstimatedBone> bones = EstimateSkeleton(body.x, all);
  ASSERT_FALSE(bones.empty());
  std::vector<int> degree(12, 0);
  for (const EstimatedBone& b : bones) {
    EXPECT_EQ(body.segment_of[b.bone.a], body.segment_of[b.bone.b]) << b.bone.a << "-" << b.bone.b;
    const double truth = (body.x.block(0, 3 * b.bone.a, 1, 3) - body.x.block(0, 3 * b.bone.b, 1, 3)).norm();
    EXPECT_NEAR(b.bone.length_mm, truth, 1e-6 * truth);
    EXPECT_LT(b.std_mm, 1e-3);
    EXPECT_EQ(b.frames, 400);
    ++degree[b.bone.a];
    ++degree[b.bone.b];
  }
  for (int d : degree) EXPECT_GE(d, 3);
}

TEST(Skeleton, UsesOnlyCoObservedFramesAndNeedsEnoughOfThem) {
  const auto body = ArticulatedBody(200, 2, 3, 62);
  Mask mask = Mask::Constant(200, 6, true);
  // Marker 0 seen in only 20 frames: below min_frames, so no bone touches it.
  for (int f = 20; f < 200; ++f) mask(f, 0) = false;
  Eigen::MatrixXd x = testing::Hide(body.x, mask);
  for (const EstimatedBone& b : EstimateSkeleton(x, mask)) {
    EXPECT_NE(b.bone.a, 0);
    EXPECT_NE(b.bone.b, 0);
  }
  SkeletonOptions loose;
  loose.min_frames = 10;
  bool touches_zero = false;
  for (const EstimatedBone& b : EstimateSkeleton(x, mask, loose)) touches_zero |= b.bone.a == 0 || b.bone.b == 0;
  EXPECT_TRUE(touches_zero);
}

TEST(Skeleton, ResolvesUnknownLengthsFromTheWindow) {
  const auto body = ArticulatedBody(100, 1, 3, 63);
  const Mask all = Mask::Constant(100, 3, true);
  const std::vector<Bone> resolved = ResolveBoneLengths({{0, 1, 0.0}, {1, 2, 55.0}}, body.x, all);
  EXPECT_NEAR(resolved[0].length_mm, (body.x.block(0, 0, 1, 3) - body.x.block(0, 3, 1, 3)).norm(), 1e-6);
  EXPECT_EQ(resolved[1].length_mm, 55.0);
}

TEST(Skeleton, ValidatesOptions) {
  SkeletonOptions o;
  o.max_std_mm = 0;
  EXPECT_FALSE(o.Validate().ok());
  o = SkeletonOptions();
  o.per_marker = 0;
  EXPECT_FALSE(o.Validate().ok());
}

}  // namespace
}  // namespace mend::streaming
