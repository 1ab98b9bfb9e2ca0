// `mend bench` against its own real mendd (child processes, loopback): every
// frame comes back, the figures are there, and --occlude gives mendd gaps to
// fill (the JSON names the protocol and mendd reports fills, not just
// pass-through). No timing is asserted: the figures are measurements.
#include <string>

#include <gtest/gtest.h>

#include "tool_run.h"

namespace {

using mend::testing::ExpectHas;
using mend::testing::RunTool;
using mend::testing::ToolRun;

const std::string kRecording = std::string(MEND_SOURCE_DIR) + "/data/85_02.c3d";
const std::string kDaemon = std::string("--daemon-binary ") + MENDD_PATH;

TEST(MendBench, OccludedFullSpeedReplayComesBackWhole) {
  const ToolRun r = RunTool("bench " + kRecording + " " + kDaemon + " --rate 0 --frames 1620 --occlude long --seed 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectHas(r.out, "\"occlusions\":\"long\"");
  ExpectHas(r.out, "\"frames_sent\":1620,\"frames_received\":1620,\"frames_published\":1620,");
  ExpectHas(r.out, "\"ended\":true");
  ExpectHas(r.out, "\"mendd_added_latency\":{");
  ExpectHas(r.out, "\"fill\":{");
  ExpectHas(r.out, "\"daemon_exit_code\":0}");
}

// With a lookahead, what mendd adds beyond it is measured from the arrival of
// the frame that released each frame; the 30 frames the end of the stream
// released are left out of that figure, and said to be.
TEST(MendBench, LatencyBeyondTheLookaheadLeavesOutTheFramesTheEndReleased) {
  ToolRun r = RunTool("bench " + kRecording + " " + kDaemon +
                      " --rate 0 --lookahead-ms 250 --occlude short --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectHas(r.out, "\"lookahead_frames\":30,");
  ExpectHas(r.out, "\"mendd_release_latency\":{\"count\":780,");
  ExpectHas(r.out, "\"mendd_added_latency\":{\"count\":810,");
  r = RunTool("bench " + kRecording + " " + kDaemon + " --rate 0 --lookahead-ms 250");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectHas(r.out, "of which after the frame that released it (publish - its receive): ");
  ExpectHas(r.out, "(n=780), the other 30 released by the end of the stream");
}

TEST(MendBench, TextReportNamesTheOcclusionsAndBadFlagsFail) {
  ToolRun r = RunTool("bench " + kRecording + " " + kDaemon + " --rate 0 --occlude flicker");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectHas(r.out, "occlusions 'flicker' seed 1: ");
  ExpectHas(r.out, "received 810 of 810 frames;");
  r = RunTool("bench " + kRecording + " " + kDaemon + " --occlude sometimes");
  EXPECT_EQ(r.exit_code, 2) << r.out;
  r = RunTool("bench " + kRecording + " " + kDaemon + " --seed 3");
  EXPECT_EQ(r.exit_code, 2) << r.out;
  ExpectHas(r.out, "--seed needs --occlude");
}

}  // namespace
