// `mend info` on the shared recordings prints the facts of
// ../shared/data/README.md (the real tool binary, run as a child process).
#include <sys/wait.h>

#include <cstdio>
#include <string>

#include <gtest/gtest.h>

namespace {

struct ToolRun {
  int exit_code = -1;
  std::string out;
};

ToolRun RunTool(const std::string& args) {
  ToolRun r;
  const std::string command = std::string(MEND_TOOL_PATH) + " " + args + " 2>&1";
  FILE* p = ::popen(command.c_str(), "r");
  if (!p) return r;
  char buffer[4096];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof(buffer), p)) > 0) r.out.append(buffer, n);
  const int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string Shared(const std::string& file) {
  return std::string(MEND_SOURCE_DIR) + "/../shared/data/" + file;
}

void ExpectHas(const std::string& out, const std::string& needle) {
  EXPECT_NE(out.find(needle), std::string::npos) << "missing " << needle << " in\n" << out;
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
