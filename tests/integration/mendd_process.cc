#include "mendd_process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <sstream>
#include <thread>

#include "client/motion_io.h"

namespace mend::integration {

Result<Process> Process::Spawn(const std::vector<std::string>& argv, const std::string& stdout_path,
                               const std::string& stderr_path) {
  std::vector<char*> cargv;
  for (const auto& a : argv) cargv.push_back(const_cast<char*>(a.c_str()));
  cargv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) return Status::Unavailable("fork failed");
  if (pid == 0) {
    auto redirect = [](const std::string& path, int target) {
      if (path.empty()) return;
      const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (fd >= 0) {
        dup2(fd, target);
        close(fd);
      }
    };
    redirect(stdout_path, 1);
    redirect(stderr_path, 2);
    execv(cargv[0], cargv.data());
    _exit(127);
  }
  Process p;
  p.pid_ = pid;
  return p;
}

Process& Process::operator=(Process&& o) noexcept {
  if (this != &o) {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      (void)Wait(std::chrono::seconds(10));
    }
    pid_ = o.pid_;
    exited_ = o.exited_;
    code_ = o.code_;
    o.pid_ = -1;
  }
  return *this;
}

Process::~Process() {
  if (pid_ > 0 && !exited_) {
    kill(pid_, SIGKILL);
    (void)Wait(std::chrono::seconds(10));
  }
}

bool Process::Running() {
  if (pid_ <= 0 || exited_) return false;
  int status = 0;
  if (waitpid(pid_, &status, WNOHANG) == pid_) {
    exited_ = true;
    code_ = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
    return false;
  }
  return true;
}

void Process::Signal(int signal) {
  if (Running()) kill(pid_, signal);
}

Result<int> Process::Wait(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (Running()) {
    if (std::chrono::steady_clock::now() > deadline)
      return Status::Unavailable("process did not exit in time");
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (pid_ <= 0) return Status::FailedPrecondition("no process");
  return code_;
}

namespace {
// Every temporary directory of this test process, removed when it exits.
struct TempDirs {
  std::mutex mu;
  std::vector<std::string> dirs;
  ~TempDirs() {
    for (const auto& d : dirs) {
      std::error_code ec;
      std::filesystem::remove_all(d, ec);
    }
  }
};
TempDirs& AllTempDirs() {
  static TempDirs dirs;
  return dirs;
}
}  // namespace

std::string TempDir(const std::string& name) {
  static std::atomic<int> counter{0};
  std::string dir = "/tmp/mend-it-" + std::to_string(getpid()) + "-" + name + "-" +
                    std::to_string(counter++);
  mkdir(dir.c_str(), 0755);
  TempDirs& all = AllTempDirs();
  std::lock_guard lock(all.mu);
  all.dirs.push_back(dir);
  return dir;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

Result<Mendd> Mendd::Start(const std::vector<std::string>& extra, const std::string& ingest,
                           const std::string& publish, const std::string& control) {
  const std::string dir = TempDir("mendd");
  const std::string ready = dir + "/ready";
  Mendd m;
  m.log_path_ = dir + "/mendd.log";
  std::vector<std::string> argv = {MENDD_PATH, "--ingest", ingest, "--publish", publish,
                                   "--control", control, "--ready-file", ready};
  argv.insert(argv.end(), extra.begin(), extra.end());
  auto p = Process::Spawn(argv, "", m.log_path_);
  if (!p.ok()) return p.status();
  m.process_ = std::move(*p);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  for (;;) {
    std::ifstream in(ready);
    if (in) {
      std::string line;
      while (std::getline(in, line)) {
        const auto eq = line.find('=');
        if (eq == std::string::npos) continue;
        const std::string key = line.substr(0, eq), value = line.substr(eq + 1);
        if (key == "ingest") m.ingest_ = value;
        if (key == "publish") m.publish_ = value;
        if (key == "control") m.control_ = value;
      }
      return m;
    }
    if (!m.process_.Running())
      return Status::Unavailable("mendd exited before it was ready: " + ReadFile(m.log_path_));
    if (std::chrono::steady_clock::now() > deadline)
      return Status::Unavailable("mendd not ready after 20 s: " + ReadFile(m.log_path_));
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

std::string Mendd::Log() const { return ReadFile(log_path_); }

Result<int> RunMend(const std::vector<std::string>& args, std::string* out,
                    std::chrono::milliseconds timeout) {
  const std::string dir = TempDir("mend");
  std::vector<std::string> argv = {MEND_TOOL_PATH};
  argv.insert(argv.end(), args.begin(), args.end());
  auto p = Process::Spawn(argv, dir + "/stdout", dir + "/stderr");
  if (!p.ok()) return p.status();
  auto code = p->Wait(timeout);
  if (out) *out = ReadFile(dir + "/stdout") + ReadFile(dir + "/stderr");
  return code;
}

std::string SharedData(const std::string& file) {
  return std::string(MEND_SOURCE_DIR) + "/../shared/data/" + file;
}

std::string BundledRecording() { return std::string(MEND_SOURCE_DIR) + "/data/85_02.c3d"; }

Result<streaming::Motion> LoadForStreaming(const std::string& path) {
  auto m = client::ReadMotion(path);
  if (!m.ok()) return m.status();
  client::DropUnlabelledChannels(&*m);
  return m;
}

}  // namespace mend::integration
