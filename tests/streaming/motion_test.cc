#include "streaming/motion.h"

#include <gtest/gtest.h>

#include "streaming/status.h"

namespace mend::streaming {
namespace {

TEST(GapReport, CountsMaximalRunsPerMarker) {
  Mask m = Mask::Constant(10, 2, true);
  m(2, 0) = m(3, 0) = m(4, 0) = false;  // one gap of 3
  m(0, 1) = false;                      // gap of 1 at the start
  m(9, 1) = false;                      // gap of 1 at the end
  GapReport r = ComputeGapReport(m);
  EXPECT_EQ(r.gap_count, 3);
  EXPECT_EQ(r.missing_marker_frames, 5);
  EXPECT_EQ(r.marker_frames, 20);
  ASSERT_EQ(r.gap_lengths.size(), 3u);
  EXPECT_EQ(r.gap_lengths.back(), 3);
  EXPECT_EQ(r.missing_per_marker[0], 3);
  EXPECT_EQ(r.max_missing_in_one_frame, 1);
  EXPECT_DOUBLE_EQ(r.missing_fraction(), 0.25);
}

TEST(Motion, FrameAtCopiesRowAndMask) {
  Motion motion;
  motion.labels = {"a", "b"};
  motion.rate_hz = 100.0;
  motion.Resize(3, 2);
  motion.position_mm.row(1) << 1, 2, 3, 4, 5, 6;
  motion.observed(1, 0) = true;
  Frame f = motion.FrameAt(1);
  EXPECT_EQ(f.sequence, 1u);
  EXPECT_EQ(f.capture_time_ns, 10'000'000);
  EXPECT_EQ(f.position_mm(4), 5.0);
  EXPECT_EQ(f.observed[0], 1);
  EXPECT_EQ(f.observed[1], 0);
}

TEST(Status, ResultCarriesValueOrError) {
  Result<int> good(7);
  ASSERT_TRUE(good.ok());
  EXPECT_EQ(*good, 7);
  Result<int> bad(Status::Corrupt("x.c3d: truncated"));
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().ToString(), "corrupt: x.c3d: truncated");
}

}  // namespace
}  // namespace mend::streaming
