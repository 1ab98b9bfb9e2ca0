#include "server/protobuf_log.h"

#include <atomic>
#include <mutex>
#include <string>

#include <google/protobuf/stubs/logging.h>
#include <spdlog/spdlog.h>

#include "server/clock.h"
#include "server/rate_limiter.h"

namespace mend::server {
namespace {

std::mutex g_mu;
RateLimiter* g_limiter = nullptr;  // guarded by g_mu; lives for the process
std::atomic<uint64_t> g_lines{0};

void Handle(google::protobuf::LogLevel level, const char* filename, int line, const std::string& message) {
  g_lines.fetch_add(1, std::memory_order_relaxed);
  const std::string where = std::string(filename != nullptr ? filename : "?") + ":" + std::to_string(line);
  uint64_t suppressed = 0;
  {
    std::lock_guard lock(g_mu);
    if (g_limiter == nullptr || !g_limiter->Allow(where, SteadyNowNs(), &suppressed)) return;
  }
  const auto spd_level = level >= google::protobuf::LOGLEVEL_ERROR     ? spdlog::level::warn
                         : level == google::protobuf::LOGLEVEL_WARNING ? spdlog::level::info
                                                                       : spdlog::level::debug;
  if (suppressed > 0) {
    spdlog::log(spd_level, "protobuf ({}): {} (and {} more since the last report)", where, message, suppressed);
  } else {
    spdlog::log(spd_level, "protobuf ({}): {}", where, message);
  }
}

}  // namespace

void RouteProtobufLogs(int64_t interval_ns) {
  {
    std::lock_guard lock(g_mu);
    delete g_limiter;
    g_limiter = new RateLimiter(interval_ns);
  }
  google::protobuf::SetLogHandler(&Handle);
}

uint64_t ProtobufLogLines() { return g_lines.load(std::memory_order_relaxed); }

}  // namespace mend::server
