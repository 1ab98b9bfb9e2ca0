#include "streaming/solvers/rigid_normalization.h"

#include <gtest/gtest.h>

#include "tests/streaming/articulated_test_util.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming::solvers {
namespace {

using namespace mend::streaming::testing;

TEST(RigidNormalization, AlignsARigidBodyExactly) {
  const auto body = ArticulatedBody(100, 1, 5, 101);
  Mask mask = Mask::Constant(100, 5, true);
  for (int f = 20; f < 60; ++f) mask(f, 4) = false;
  const RigidAlignment a = AlignWindow(Hide(body.x, mask), mask, RigidNormalizationOptions());
  EXPECT_LT(a.rms_residual_mm, 1e-6);
  const Eigen::MatrixXd aligned = TransformWindow(body.x, a.frame_to_reference, false);
  // Every frame of a rigid body maps onto the same shape, including the hidden marker.
  for (int f = 1; f < 100; ++f) EXPECT_LT((aligned.row(f) - aligned.row(0)).norm(), 1e-6);
  const Eigen::MatrixXd back = TransformWindow(aligned, a.frame_to_reference, true);
  EXPECT_LT((back - body.x).norm(), 1e-8 * body.x.norm());
}

TEST(RigidNormalization, FitsOnMarkersSeenThroughoutSoAGapDoesNotMoveTheFrame) {
  const auto body = ArticulatedBody(100, 2, 4, 102);
  Mask mask = Mask::Constant(100, 8, true);
  for (int f = 40; f < 70; ++f) mask(f, 6) = false;
  const RigidAlignment a = AlignWindow(Hide(body.x, mask), mask, RigidNormalizationOptions());
  EXPECT_EQ(a.weights(6), 0.0);
  RigidNormalizationOptions keep;
  keep.gappy_weight = 1.0;
  const RigidAlignment b = AlignWindow(Hide(body.x, mask), mask, keep);
  EXPECT_GT(b.weights(6), 0.0);
}

TEST(RigidNormalization, FramesWithFewMarkersBorrowANeighbourRotation) {
  const auto body = ArticulatedBody(60, 1, 4, 103);
  Mask mask = Mask::Constant(60, 4, true);
  for (int m = 1; m < 4; ++m) mask(30, m) = false;  // one marker left in frame 30
  const RigidAlignment a = AlignWindow(Hide(body.x, mask), mask, RigidNormalizationOptions());
  EXPECT_TRUE(a.frame_to_reference[30].rotation.isApprox(a.frame_to_reference[29].rotation, 0.05));
}

}  // namespace
}  // namespace mend::streaming::solvers
