// tools/python/every_nth_frame.py, as the README's 60 Hz figures use it: the
// bundled recording written as CSV by `mend fill`, every second frame kept,
// read back by mend's own CSV reader at half the rate with the kept frames'
// positions unchanged; and played backwards (--reverse), as the README's
// reversed figures use it.
#include <unistd.h>

#include <string>

#include <gtest/gtest.h>

#include "client/motion_io.h"
#include "mendd_process.h"
#include "tool_run.h"

namespace mend::integration {
namespace {

using mend::testing::ExpectHas;
using mend::testing::RunTool;
using mend::testing::ToolRun;

ToolRun RunPython(const std::string& args) {
  return mend::testing::RunCommand("/usr/bin/python3 " + std::string(MEND_SOURCE_DIR) +
                                   "/tools/python/every_nth_frame.py " + args);
}

TEST(EveryNthFrame, KeepsEverySecondFrameAtHalfTheRateOrPlaysItBackwards) {
  if (access("/usr/bin/python3", X_OK) != 0) GTEST_SKIP() << "no /usr/bin/python3";
  const std::string dir = TempDir("nth");
  const std::string full = dir + "/full.csv", half = dir + "/half.csv";
  ToolRun r = RunTool("fill " + BundledRecording() + " " + full + " --method stream");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  r = RunPython(full + " " + half + " 2");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectHas(r.out, "405 of 810 frames, 120 Hz -> 60 Hz");
  auto original = client::ReadMotion(BundledRecording());
  ASSERT_TRUE(original.ok()) << original.status().ToString();
  auto kept = client::ReadMotion(half);
  ASSERT_TRUE(kept.ok()) << kept.status().ToString();
  ASSERT_EQ(kept->frame_count(), 405);
  EXPECT_DOUBLE_EQ(kept->rate_hz, 60.0);
  ASSERT_EQ(kept->labels, original->labels);
  for (int f = 0; f < kept->frame_count(); ++f)
    for (int m = 0; m < kept->marker_count(); ++m) {
      ASSERT_TRUE(kept->observed(f, m)) << f << " " << m;
      for (int c = 0; c < 3; ++c)
        ASSERT_EQ(float(kept->position_mm(f, 3 * m + c)), float(original->position_mm(2 * f, 3 * m + c)))
            << "frame " << f << " marker " << m;
    }
  // --reverse: the same frames in reverse order, at the same rate.
  const std::string reversed = dir + "/reversed.csv";
  r = RunPython(full + " " + reversed + " 1 --reverse");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectHas(r.out, "810 of 810 frames, 120 Hz -> 120 Hz");
  auto back = client::ReadMotion(reversed);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->frame_count(), 810);
  EXPECT_DOUBLE_EQ(back->rate_hz, 120.0);
  for (int f = 0; f < back->frame_count(); ++f)
    for (int c = 0; c < 3 * back->marker_count(); ++c)
      ASSERT_EQ(float(back->position_mm(f, c)), float(original->position_mm(809 - f, c))) << "frame " << f;
  // A bad N and a file that is not mend's CSV are refused with a message.
  r = RunPython(full + " " + half + " 0");
  EXPECT_EQ(r.exit_code, 2);
  ExpectHas(r.out, "N must be an integer >= 1");
  r = RunPython(BundledRecording() + " " + half + " 2");
  EXPECT_EQ(r.exit_code, 1);
  ExpectHas(r.out, "cannot read");
}

}  // namespace
}  // namespace mend::integration
