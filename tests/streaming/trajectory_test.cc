#include "streaming/solvers/trajectory.h"

#include <gtest/gtest.h>

#include "streaming/solvers/registry.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming::solvers {
namespace {

using namespace mend::streaming::testing;

TEST(Trajectory, LayoutRoundTripsAndMapsTheMask) {
  const Eigen::MatrixXd x = LowRankWindow(97, 5, 2, 81);
  for (int stride : {10, 5, 3}) {
    TrajectoryOptions o;
    o.segment_frames = 10;
    o.stride_frames = stride;
    const TrajectoryLayout l = MakeTrajectoryLayout(97, 5, o);
    const Eigen::MatrixXd t = ToTrajectories(x, l);
    EXPECT_EQ(t.rows(), l.segments * 5);
    EXPECT_EQ(t.cols(), 30);
    EXPECT_LT((FromTrajectories(t, l) - x).norm(), 1e-12 * x.norm());
    Mask m = Mask::Constant(97, 5, true);
    m(13, 2) = false;
    const Mask tm = ToTrajectoryMask(m, l);
    // Frame 13 of marker 2 is offset 13 - s * stride of every segment s covering it.
    for (int s = 0; s < l.segments; ++s) {
      const int k = 13 - s * l.stride;
      if (k >= 0 && k < 10) {
        EXPECT_FALSE(tm(s * 5 + 2, k));
      }
    }
    // Padding past the last frame is missing.
    const int last_start = (l.segments - 1) * l.stride;
    for (int k = 97 - last_start; k < 10; ++k) EXPECT_FALSE(tm((l.segments - 1) * 5, k));
    EXPECT_GE(last_start + 10, 97);
  }
}

TEST(Trajectory, ShortGapsFilledWithAnyInnerSolver) {
  const Eigen::MatrixXd truth = LowRankWindow(240, 10, 3, 82);
  const Mask mask = CutGaps(240, 10, 10, 8, 83);
  const Eigen::MatrixXd x = Hide(truth, mask);
  for (const char* inner : {"soft_impute", "schatten_p"}) {
    auto solver = MakeSolver(inner, {{"rigid", "0"}, {"trajectory_frames", "40"}});
    ASSERT_TRUE(solver.ok()) << solver.status().ToString();
    EXPECT_EQ((*solver)->name(), std::string("trajectory+") + inner);
    auto r = (*solver)->Solve(WindowProblem(x, mask));
    ASSERT_TRUE(r.ok());
    EXPECT_TRUE(r->completed_mm.allFinite());
    EXPECT_LT(MissingMeanError(r->completed_mm, truth, mask), MissingMeanError(InterpolateGaps(x, mask), truth, mask))
        << inner;
  }
}

TEST(Trajectory, RejectsBadSegment) {
  EXPECT_FALSE(MakeSolver("soft_impute", {{"trajectory_frames", "1"}}).ok());
  EXPECT_FALSE(MakeSolver("soft_impute", {{"trajectory_frames", "10"}, {"trajectory_stride", "11"}}).ok());
}

}  // namespace
}  // namespace mend::streaming::solvers
