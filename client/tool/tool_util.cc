#include "client/tool/tool_util.h"

#include <signal.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <sstream>
#include <thread>

#include "client/motion_io.h"
#include "streaming/occlusion.h"

namespace mend::tool {

Result<client::CurveKeys> CurveKeysFromArgs(const Args& args) {
  const std::string server = args.GetOr("curve-server-key", "");
  const std::string base = args.GetOr("curve-key", "");
  if (server.empty() && base.empty()) return client::CurveKeys{};
  if (server.empty() || base.empty())
    return Status::InvalidArgument("--curve-server-key and --curve-key go together");
  return client::LoadCurveKeys(server, base);
}

std::string JsonString(const std::string& s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20) {
          char buffer[8];
          std::snprintf(buffer, sizeof(buffer), "\\u%04x", c);
          out += buffer;
        } else {
          out.push_back(static_cast<char>(c));
        }
    }
  }
  return out + "\"";
}

std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.10g", v);
  return buffer;
}

Result<std::string> CutNamedOcclusions(const std::string& name, long long seed, streaming::Motion* motion,
                                       bool* bad_name) {
  *bad_name = false;
  auto protocol = streaming::ParseOcclusionProtocol(name);
  if (!protocol.ok()) {
    *bad_name = true;
    return protocol.status();
  }
  auto mask = streaming::CutOcclusions(motion->observed, motion->rate_hz, *protocol, static_cast<uint64_t>(seed));
  if (!mask.ok()) return mask.status();
  const long long cut = (motion->observed && !mask->array()).count();
  motion->observed = *mask;
  return "; occlusions '" + name + "' seed " + std::to_string(seed) + ": " + std::to_string(cut) +
         " marker-frames cut";
}

Result<streaming::Motion> LoadRecording(const std::string& path, bool keep_unlabelled) {
  auto motion = client::ReadMotion(path);
  if (!motion.ok()) return motion.status();
  if (!keep_unlabelled) client::DropUnlabelledChannels(&*motion);
  if (motion->frame_count() == 0 || motion->marker_count() == 0)
    return Status::InvalidArgument(path + ": no frames or no markers");
  if (!(motion->rate_hz > 0)) return Status::InvalidArgument(path + ": no frame rate");
  return motion;
}

std::string StreamIdForPath(const std::string& path) {
  std::string name = path;
  const auto slash = name.find_last_of('/');
  if (slash != std::string::npos) name = name.substr(slash + 1);
  const auto dot = name.find_last_of('.');
  if (dot != std::string::npos && dot > 0) name.resize(dot);
  if (name.size() > 64) name.resize(64);
  return name.empty() ? "stream" : name;
}

DurationSummary Summarize(std::vector<int64_t> v) {
  DurationSummary s;
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  auto q = [&](double p) {
    const size_t rank = static_cast<size_t>(std::ceil(p * double(v.size())));
    return double(v[std::clamp<size_t>(rank, 1, v.size()) - 1]);
  };
  s.count = v.size();
  s.p50_ns = q(0.50);
  s.p99_ns = q(0.99);
  s.p999_ns = q(0.999);
  s.max_ns = double(v.back());
  double sum = 0;
  for (int64_t x : v) sum += double(x);
  s.mean_ns = sum / double(v.size());
  return s;
}

void PrintAddedLatency(const DurationSummary& added, const DurationSummary& release, size_t frames) {
  std::printf("latency added by mendd (publish - receive): %s\n", added.Text().c_str());
  std::string ended;
  if (release.count < frames)
    ended = ", the other " + std::to_string(frames - release.count) + " released by the end of the stream";
  std::printf("  of which after the frame that released it (publish - its receive): %s%s\n",
              release.Text().c_str(), ended.c_str());
}

std::string DurationSummary::Json() const {
  return "{\"count\":" + std::to_string(count) + ",\"p50_us\":" + JsonNumber(p50_ns / 1e3) +
         ",\"p99_us\":" + JsonNumber(p99_ns / 1e3) + ",\"p999_us\":" + JsonNumber(p999_ns / 1e3) +
         ",\"max_us\":" + JsonNumber(max_ns / 1e3) + ",\"mean_us\":" + JsonNumber(mean_ns / 1e3) +
         "}";
}

std::string DurationSummary::Text() const {
  char buffer[160];
  std::snprintf(buffer, sizeof(buffer), "p50 %.1f us, p99 %.1f us, p99.9 %.1f us, max %.1f us (n=%llu)",
                p50_ns / 1e3, p99_ns / 1e3, p999_ns / 1e3, max_ns / 1e3,
                static_cast<unsigned long long>(count));
  return buffer;
}

Machine DescribeMachine() {
  Machine m;
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpuinfo, line)) {
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos) {
        m.cpu_model = line.substr(colon + 1);
        m.cpu_model.erase(0, m.cpu_model.find_first_not_of(" \t"));
      }
      break;
    }
  }
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof(set), &set) == 0) m.cores = CPU_COUNT(&set);
  if (m.cores <= 0) m.cores = static_cast<int>(std::thread::hardware_concurrency());
  return m;
}

std::string Machine::Json() const {
  return "{\"cpu\":" + JsonString(cpu_model) + ",\"cores\":" + std::to_string(cores) + "}";
}

int64_t RealtimeNowNs() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

Result<ChildProcess> ChildProcess::Spawn(const std::vector<std::string>& argv,
                                         const std::string& stderr_path) {
  if (argv.empty()) return Status::InvalidArgument("no program to run");
  if (access(argv[0].c_str(), X_OK) != 0)
    return Status::NotFound("'" + argv[0] + "' is not an executable file");
  std::vector<char*> cargv;
  for (const auto& a : argv) cargv.push_back(const_cast<char*>(a.c_str()));
  cargv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) return Status::Unavailable("fork failed");
  if (pid == 0) {
    if (!stderr_path.empty()) {
      const int fd = open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) {
        dup2(fd, 2);
        close(fd);
      }
    }
    execv(cargv[0], cargv.data());
    _exit(127);
  }
  return ChildProcess(pid);
}

ChildProcess::ChildProcess(ChildProcess&& other) noexcept
    : pid_(other.pid_), exit_code_(other.exit_code_), exited_(other.exited_) {
  other.pid_ = -1;
}

ChildProcess& ChildProcess::operator=(ChildProcess&& other) noexcept {
  if (this != &other) {
    if (pid_ > 0 && !exited_) (void)Stop(SIGTERM, std::chrono::seconds(5));
    pid_ = other.pid_;
    exit_code_ = other.exit_code_;
    exited_ = other.exited_;
    other.pid_ = -1;
  }
  return *this;
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0 && !exited_) {
    if (!Stop(SIGTERM, std::chrono::seconds(5)).ok()) {
      kill(pid_, SIGKILL);
      (void)Wait(std::chrono::seconds(5));
    }
  }
}

bool ChildProcess::Running() {
  if (pid_ <= 0 || exited_) return false;
  int status = 0;
  const pid_t r = waitpid(pid_, &status, WNOHANG);
  if (r == pid_) {
    exited_ = true;
    exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
    return false;
  }
  return true;
}

Result<int> ChildProcess::Wait(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (Running()) {
    if (std::chrono::steady_clock::now() >= deadline)
      return Status::Unavailable("process " + std::to_string(pid_) + " did not exit in time");
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (pid_ <= 0) return Status::FailedPrecondition("no process");
  return exit_code_;
}

Result<int> ChildProcess::Stop(int signal, std::chrono::milliseconds timeout) {
  if (Running()) kill(pid_, signal);
  return Wait(timeout);
}

Result<std::map<std::string, std::string>> WaitForReadyFile(const std::string& path,
                                                            std::chrono::milliseconds timeout,
                                                            ChildProcess* child) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    std::ifstream in(path);
    if (in) {
      std::map<std::string, std::string> values;
      std::string line;
      while (std::getline(in, line)) {
        const auto eq = line.find('=');
        if (eq != std::string::npos) values[line.substr(0, eq)] = line.substr(eq + 1);
      }
      return values;
    }
    if (child && !child->Running())
      return Status::Unavailable("mendd exited before it was ready");
    if (std::chrono::steady_clock::now() >= deadline)
      return Status::Unavailable("mendd was not ready within " + std::to_string(timeout.count()) +
                                 " ms (no " + path + ")");
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

}  // namespace mend::tool
