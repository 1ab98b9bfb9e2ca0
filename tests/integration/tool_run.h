// Runs the real `mend` tool as a child process and captures what it prints
// (stdout and stderr together) and its exit code.
#ifndef MEND_TESTS_INTEGRATION_TOOL_RUN_H_
#define MEND_TESTS_INTEGRATION_TOOL_RUN_H_

#include <sys/wait.h>

#include <cstdio>
#include <string>

#include <gtest/gtest.h>

namespace mend::testing {

struct ToolRun {
  int exit_code = -1;
  std::string out;
};

// Runs one shell command line, stderr merged into stdout.
inline ToolRun RunCommand(const std::string& command_line) {
  ToolRun r;
  const std::string command = command_line + " 2>&1";
  FILE* p = ::popen(command.c_str(), "r");
  if (!p) return r;
  char buffer[4096];
  size_t n;
  while ((n = std::fread(buffer, 1, sizeof(buffer), p)) > 0) r.out.append(buffer, n);
  const int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// `args` is appended to the tool's path as one shell command line.
inline ToolRun RunTool(const std::string& args) { return RunCommand(std::string(MEND_TOOL_PATH) + " " + args); }

inline void ExpectHas(const std::string& out, const std::string& needle) {
  EXPECT_NE(out.find(needle), std::string::npos) << "missing " << needle << " in\n" << out;
}

}  // namespace mend::testing

#endif  // MEND_TESTS_INTEGRATION_TOOL_RUN_H_
