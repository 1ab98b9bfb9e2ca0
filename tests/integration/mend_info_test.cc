// `mend info` on the shared recordings prints the facts of
// ../shared/data/README.md (the real tool binary, run as a child process).
#include <string>

#include <gtest/gtest.h>

#include "tool_run.h"

namespace {

using mend::testing::ExpectHas;
using mend::testing::RunTool;
using mend::testing::ToolRun;

std::string Shared(const std::string& file) {
  return std::string(MEND_SOURCE_DIR) + "/../shared/data/" + file;
}

TEST(MendInfo, RollingRecordingGapReportMatchesTheDataReadme) {
  const ToolRun r = RunTool("info --json " + Shared("03_rolling.c3d"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectHas(r.out, "\"frames\":2305,\"rate_hz\":175,");
  ExpectHas(r.out, "\"markers\":68,");
  ExpectHas(r.out, "\"missing_marker_frames\":35965,\"missing_fraction\":0.2294564247,");
  ExpectHas(r.out, "\"gap_count\":215,\"gap_frames\":{\"min\":1,\"median\":108,");
  ExpectHas(r.out, "\"max\":1895}");
  ExpectHas(r.out, "\"max_missing_in_one_frame\":30,");
  ExpectHas(r.out, "\"most_missing\":[{\"label\":\"LR_FME\",\"missing_frames\":1895,");
}

TEST(MendInfo, HdmRecordingDropsItsThreeJunkChannels) {
  ToolRun r = RunTool("info --json " + Shared("HDM_mm_01-02_03_120.c3d"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectHas(r.out, "\"frames\":3990,\"rate_hz\":120,");
  ExpectHas(r.out, "\"channels\":44,\"markers\":41,");
  ExpectHas(r.out, "\"unlabelled_dropped\":[\"*0\",\"*1\",\"*2\"]");
  ExpectHas(r.out, "\"gap_count\":0,");
  r = RunTool("info --json --keep-unlabelled " + Shared("HDM_mm_01-02_03_120.c3d"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectHas(r.out, "\"channels\":44,\"markers\":44,");
  ExpectHas(r.out, "\"unlabelled_kept\":[\"*0\",\"*1\",\"*2\"]");
}

TEST(MendInfo, BundledRecordingTextReport) {
  const ToolRun r = RunTool("info " + std::string(MEND_SOURCE_DIR) + "/data/85_02.c3d");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  ExpectHas(r.out, "810 at 120 Hz (6.750 s)");
  ExpectHas(r.out, "markers       41");
  ExpectHas(r.out, "gaps          none");
}

TEST(MendInfo, BadFilesAndUsageFailWithAMessage) {
  ToolRun r = RunTool("info /nonexistent/x.c3d");
  EXPECT_EQ(r.exit_code, 1);
  ExpectHas(r.out, "no such file");
  r = RunTool("info " + Shared("03_rolling_labels.xml"));
  EXPECT_EQ(r.exit_code, 1);
  ExpectHas(r.out, "unknown motion file extension");
  r = RunTool("info");
  EXPECT_EQ(r.exit_code, 2);
  r = RunTool("info --bogus " + Shared("85_02.c3d"));
  EXPECT_EQ(r.exit_code, 2);
  ExpectHas(r.out, "unknown flag --bogus");
}

}  // namespace
