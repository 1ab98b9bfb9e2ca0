// Test helpers: a real mendd (or mend, or python) as a child process.
#ifndef MEND_TESTS_INTEGRATION_MENDD_PROCESS_H_
#define MEND_TESTS_INTEGRATION_MENDD_PROCESS_H_

#include <sys/types.h>

#include <chrono>
#include <map>
#include <string>
#include <vector>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::integration {

// A child process; killed (SIGKILL) and reaped on destruction if still running.
class Process {
 public:
  Process() = default;
  // stdout goes to `stdout_path` if given, stderr to `stderr_path` if given.
  static Result<Process> Spawn(const std::vector<std::string>& argv, const std::string& stdout_path = "",
                               const std::string& stderr_path = "");
  Process(Process&& o) noexcept { *this = std::move(o); }
  Process& operator=(Process&& o) noexcept;
  ~Process();

  bool Running();
  void Signal(int signal);
  // Exit code, or -signal; Unavailable on timeout.
  Result<int> Wait(std::chrono::milliseconds timeout);
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
  int code_ = 0;
};

// mendd with a ready file, on loopback.
class Mendd {
 public:
  // Starts mendd with `extra` flags on tcp://127.0.0.1:* (or the given
  // endpoints: to restart on the same ports) and waits until it is ready.
  static Result<Mendd> Start(const std::vector<std::string>& extra = {},
                             const std::string& ingest = "tcp://127.0.0.1:*",
                             const std::string& publish = "tcp://127.0.0.1:*",
                             const std::string& control = "tcp://127.0.0.1:*");
  Mendd() = default;
  Mendd(Mendd&&) = default;
  Mendd& operator=(Mendd&&) = default;

  const std::string& ingest() const { return ingest_; }
  const std::string& publish() const { return publish_; }
  const std::string& control() const { return control_; }
  const std::string& log_path() const { return log_path_; }
  Process& process() { return process_; }
  std::string Log() const;  // its stderr so far

 private:
  Process process_;
  std::string ingest_, publish_, control_, log_path_;
};

// Runs `mend ARGS...` to completion; returns the exit code, *out gets stdout.
Result<int> RunMend(const std::vector<std::string>& args, std::string* out = nullptr,
                    std::chrono::milliseconds timeout = std::chrono::seconds(120));

// A fresh temporary directory for one test.
std::string TempDir(const std::string& name);

// How long a test gives a subscriber process (mend record, the Python
// subscriber) to subscribe before it sends: a SUB socket cannot tell when its
// subscription has reached mendd, and a loaded machine's exec, connect and
// handshake take far more than the milliseconds a full-speed replay lasts.
constexpr std::chrono::seconds kSubscriptionSettle{3};
std::string ReadFile(const std::string& path);

// The shared recordings (`../shared/data`), read and with unlabelled channels
// dropped, the way `mend replay` sends them; plus the bundled one.
std::string SharedData(const std::string& file);
std::string BundledRecording();  // data/85_02.c3d in the repository
Result<streaming::Motion> LoadForStreaming(const std::string& path);

}  // namespace mend::integration

#endif  // MEND_TESTS_INTEGRATION_MENDD_PROCESS_H_
