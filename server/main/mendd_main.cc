// mendd: the repair daemon. Parses and validates its settings (flags and an
// optional config file), binds its endpoints, runs until SIGINT/SIGTERM, drains
// every stream and exits 0. Exit codes: 2 bad configuration (including a CURVE
// key file that is missing, malformed or readable by others), 1 run-time failure.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "server/config.h"
#include "server/daemon.h"
#include "server/protobuf_log.h"

namespace {

// mendd-only flags (not daemon settings): --ready-file PATH is written with the
// bound endpoints once mendd accepts connections and handles signals (tests and
// scripts wait for it).
struct MainFlags {
  std::string ready_file;
};

std::vector<std::string> TakeMainFlags(std::vector<std::string> args, MainFlags* flags) {
  std::vector<std::string> rest;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--ready-file" && i + 1 < args.size()) {
      flags->ready_file = args[++i];
    } else if (a.rfind("--ready-file=", 0) == 0) {
      flags->ready_file = a.substr(std::string("--ready-file=").size());
    } else {
      rest.push_back(a);
    }
  }
  return rest;
}

bool WriteReadyFile(const std::string& path, const mend::server::Daemon& daemon) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) return false;
    out << "ingest=" << daemon.bound_ingest() << "\n"
        << "publish=" << daemon.bound_publish() << "\n"
        << "control=" << daemon.bound_control() << "\n";
    if (!out) return false;
  }
  return std::rename(tmp.c_str(), path.c_str()) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  auto logger = spdlog::stderr_color_mt("mendd");
  logger->set_pattern("[%Y-%m-%d %H:%M:%S.%e] [mendd] [%l] %v");
  spdlog::set_default_logger(logger);

  MainFlags main_flags;
  const std::vector<std::string> args =
      TakeMainFlags(std::vector<std::string>(argv + 1, argv + argc), &main_flags);
  auto parsed = mend::server::ParseDaemonArgs(args);
  if (!parsed.ok()) {
    std::fprintf(stderr, "mendd: %s\n(see mendd --help)\n", parsed.status().message().c_str());
    return 2;
  }
  if (parsed->help) {
    std::fputs(mend::server::DaemonUsage().c_str(), stdout);
    std::fputs("  --ready-file PATH       write the bound endpoints to PATH once ready\n", stdout);
    return 0;
  }
  if (parsed->version) {
    std::printf("mendd %s\n", mend::server::kDaemonVersion);
    return 0;
  }
  const mend::server::DaemonConfig& config = parsed->config;
  spdlog::set_level(spdlog::level::from_str(config.log_level));
  spdlog::flush_on(spdlog::level::info);
  // Before any socket exists: libprotobuf's own complaints about hostile
  // input are logged through spdlog, at most once per interval.
  mend::server::RouteProtobufLogs(config.log_interval_ms * 1'000'000);

  mend::server::Daemon daemon(config);
  if (mend::Status s = daemon.Start(); !s.ok()) {
    spdlog::critical("{}", s.ToString());
    // Key files are read here, not while parsing: a bad one is bad configuration.
    const bool bad_config = s.code() == mend::StatusCode::kInvalidArgument ||
                            s.code() == mend::StatusCode::kNotFound;
    return bad_config ? 2 : 1;
  }
  bool ready_ok = true;
  mend::Status run = daemon.Run(true, [&] {
    if (!main_flags.ready_file.empty() && !WriteReadyFile(main_flags.ready_file, daemon)) {
      spdlog::critical("cannot write --ready-file '{}'", main_flags.ready_file);
      ready_ok = false;
      daemon.RequestStop();
    }
  });
  if (!run.ok()) {
    // A stuck thread: the daemon cannot be destroyed cleanly; leave now.
    spdlog::critical("{}", run.ToString());
    spdlog::shutdown();
    std::_Exit(1);
  }
  return ready_ok ? 0 : 1;
}
