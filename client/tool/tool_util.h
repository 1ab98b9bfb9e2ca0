// Helpers shared by the daemon-facing `mend` subcommands (replay, record,
// fill, status, bench): JSON text, loading a recording the way every command
// does, latency summaries, the machine description, and running mendd as a
// child process.
#ifndef MEND_CLIENT_TOOL_TOOL_UTIL_H_
#define MEND_CLIENT_TOOL_TOOL_UTIL_H_

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "client/curve_keys.h"
#include "client/tool/command.h"
#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::tool {

// The CURVE flags of the daemon-facing commands (status, replay, record):
// --curve-server-key FILE (mendd's public key file) and --curve-key BASE (this
// client's pair BASE.pub/BASE.key from `mend keygen BASE`), both or neither.
// Empty keys when neither is given; InvalidArgument or NotFound otherwise.
inline constexpr const char* kCurveFlagsUsage =
    "  --curve-server-key F   mendd's public key file (mendd.pub): connect with CURVE\n"
    "  --curve-key BASE       with --curve-server-key: this client's key pair BASE.pub and\n"
    "                         BASE.key (from `mend keygen BASE`)\n";
Result<client::CurveKeys> CurveKeysFromArgs(const Args& args);

std::string JsonString(const std::string& s);
std::string JsonNumber(double v);  // null for NaN/inf

// Reads FILE (.c3d/.trc/.csv) and, unless keep_unlabelled, drops the
// unlabelled '*N' channels (client/motion_io.h), like `mend info` and `eval`.
Result<streaming::Motion> LoadRecording(const std::string& path, bool keep_unlabelled);

// Cuts occlusion protocol `name` (seed) into motion->observed, as `mend replay
// --occlude` and `mend bench --occlude` do, and returns the note they print
// ("; occlusions 'long' seed 1: 3042 marker-frames cut"). Errors: an unknown
// protocol (*bad_name set) or a recording too small for it.
Result<std::string> CutNamedOcclusions(const std::string& name, long long seed, streaming::Motion* motion,
                                       bool* bad_name);

// "85_02" for ".../85_02.c3d".
std::string StreamIdForPath(const std::string& path);

// Summary of a set of durations in ns (exact: sorts a copy).
struct DurationSummary {
  uint64_t count = 0;
  double p50_ns = 0, p99_ns = 0, p999_ns = 0, max_ns = 0, mean_ns = 0;
  std::string Json() const;  // {"count":..,"p50_us":..,...} in microseconds
  std::string Text() const;  // "p50 41.2 us, p99 88.0 us, p99.9 120.1 us, max 301.5 us (n=810)"
};
DurationSummary Summarize(std::vector<int64_t> values_ns);
// The two lines of mendd's added latency that mend bench and mend record
// print: `added` over every frame, and `release` (publish - the receive of the
// frame that released it) over the `frames` minus those the end released.
void PrintAddedLatency(const DurationSummary& added, const DurationSummary& release, size_t frames);

// "AMD EPYC 7B13" and the cores this process may run on.
struct Machine {
  std::string cpu_model;
  int cores = 0;
  std::string Json() const;
};
Machine DescribeMachine();

// CLOCK_REALTIME in ns (comparable with mendd's timestamps on one host).
int64_t RealtimeNowNs();

// A child process (mendd for `mend bench`). The destructor sends SIGTERM and
// waits (then SIGKILL after 5 s) if it is still running.
class ChildProcess {
 public:
  // argv[0] is the executable path. stderr goes to `stderr_path` (empty = inherit).
  static Result<ChildProcess> Spawn(const std::vector<std::string>& argv,
                                    const std::string& stderr_path = "");
  ChildProcess(ChildProcess&& other) noexcept;
  ChildProcess& operator=(ChildProcess&& other) noexcept;
  ~ChildProcess();

  pid_t pid() const { return pid_; }
  bool Running();
  // Sends `signal`; waits up to `timeout` for exit. The exit code, or -signal
  // if it was killed by one; DeadlineExceeded-like Unavailable when it did
  // not exit in time.
  Result<int> Stop(int signal, std::chrono::milliseconds timeout);
  Result<int> Wait(std::chrono::milliseconds timeout);

 private:
  explicit ChildProcess(pid_t pid) : pid_(pid) {}
  pid_t pid_ = -1;
  int exit_code_ = 0;
  bool exited_ = false;
};

// Waits for mendd's --ready-file (key=value lines) to appear.
Result<std::map<std::string, std::string>> WaitForReadyFile(const std::string& path,
                                                            std::chrono::milliseconds timeout,
                                                            ChildProcess* child = nullptr);

}  // namespace mend::tool

#endif  // MEND_CLIENT_TOOL_TOOL_UTIL_H_
