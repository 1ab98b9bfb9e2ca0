#include "server/config.h"

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <limits>
#include <sstream>

#include "streaming/session_timing.h"

namespace mend::server {
namespace {

std::string Trim(const std::string& s) {
  size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  size_t e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

std::string Canonical(std::string name) {
  for (char& c : name)
    if (c == '_') c = '-';
  return name;
}

Status ParseInt(const std::string& name, const std::string& value, int64_t* out) {
  char* end = nullptr;
  errno = 0;
  long long v = std::strtoll(value.c_str(), &end, 10);
  if (value.empty() || *end != '\0' || errno != 0)
    return Status::InvalidArgument(name + ": '" + value + "' is not an integer");
  *out = v;
  return Status::Ok();
}

Status ParseDouble(const std::string& name, const std::string& value, double* out) {
  char* end = nullptr;
  errno = 0;
  double v = std::strtod(value.c_str(), &end);
  if (value.empty() || *end != '\0' || errno != 0 || !std::isfinite(v))
    return Status::InvalidArgument(name + ": '" + value + "' is not a number");
  *out = v;
  return Status::Ok();
}

struct Setting {
  const char* name;
  const char* help;
  std::function<Status(const std::string& name, const std::string& value, DaemonConfig*)> set;
  std::function<std::string(const DaemonConfig&)> show;
};

template <typename T>
Setting IntSetting(const char* name, const char* help, T DaemonConfig::*field) {
  return Setting{name, help,
                 [field](const std::string& n, const std::string& v, DaemonConfig* c) {
                   int64_t x = 0;
                   if (Status s = ParseInt(n, v, &x); !s.ok()) return s;
                   if (x < static_cast<int64_t>(std::numeric_limits<T>::min()) ||
                       x > static_cast<int64_t>(std::numeric_limits<T>::max()))
                     return Status::InvalidArgument(n + ": '" + v + "' is out of range");
                   c->*field = static_cast<T>(x);
                   return Status::Ok();
                 },
                 [field](const DaemonConfig& c) { return std::to_string(c.*field); }};
}

Setting DoubleSetting(const char* name, const char* help, double DaemonConfig::*field) {
  return Setting{name, help,
                 [field](const std::string& n, const std::string& v, DaemonConfig* c) {
                   return ParseDouble(n, v, &(c->*field));
                 },
                 [field](const DaemonConfig& c) {
                   std::ostringstream o;
                   o << c.*field;
                   return o.str();
                 }};
}

Setting StringSetting(const char* name, const char* help, std::string DaemonConfig::*field) {
  return Setting{name, help,
                 [field](const std::string&, const std::string& v, DaemonConfig* c) {
                   c->*field = v;
                   return Status::Ok();
                 },
                 [field](const DaemonConfig& c) { return c.*field; }};
}

const std::vector<Setting>& Settings() {
  static const std::vector<Setting> kSettings = {
      StringSetting("ingest", "endpoint to bind for producers (PULL), e.g. tcp://127.0.0.1:7001",
                    &DaemonConfig::ingest_endpoint),
      StringSetting("publish", "endpoint to bind for subscribers (PUB), e.g. tcp://127.0.0.1:7002",
                    &DaemonConfig::publish_endpoint),
      StringSetting("control", "endpoint to bind for status/reset (REP), e.g. tcp://127.0.0.1:7003",
                    &DaemonConfig::control_endpoint),
      DoubleSetting("lookahead-ms", "frames held back before publishing, in ms (0 = causal)",
                    &DaemonConfig::lookahead_ms),
      DoubleSetting("window-ms", "history the models learn from, in ms", &DaemonConfig::window_ms),
      StringSetting("method", "session method: local, global, hold", &DaemonConfig::method),
      StringSetting("late-solves", "a window solve late for its frame: adopt (on arrival) or wait",
                    &DaemonConfig::late_solves),
      IntSetting("idle-timeout-ms", "end a stream that sent nothing for this long",
                 &DaemonConfig::idle_timeout_ms),
      IntSetting("reorder-frames", "out-of-order frames held per stream before a gap is declared",
                 &DaemonConfig::reorder_frames),
      IntSetting("max-message-bytes", "largest ingest message accepted (ZMQ_MAXMSGSIZE)",
                 &DaemonConfig::max_message_bytes),
      IntSetting("ingest-hwm", "ingest receive high-water mark (messages)", &DaemonConfig::ingest_hwm),
      IntSetting("publish-hwm", "publish send high-water mark per subscriber (messages)",
                 &DaemonConfig::publish_hwm),
      IntSetting("publish-queue", "messages queued from workers to the publisher thread",
                 &DaemonConfig::publish_queue_messages),
      IntSetting("stream-queue", "frames queued per stream for its worker before rejecting",
                 &DaemonConfig::stream_queue_frames),
      IntSetting("overload-wait-ms", "wait this long for room in a full stream queue before rejecting",
                 &DaemonConfig::overload_wait_ms),
      IntSetting("max-streams", "most streams known at once", &DaemonConfig::max_streams),
      IntSetting("max-memory-mb",
                 "memory the streams' sessions and queues may hold together, MiB (0 = half the "
                 "physical memory)",
                 &DaemonConfig::max_memory_mb),
      IntSetting("memory-wait-ms",
                 "a stream that fits once ended streams' window solves finish waits this long for "
                 "them before it is refused",
                 &DaemonConfig::memory_wait_ms),
      IntSetting("drain-timeout-ms", "longest shutdown drain before giving up (exit 1)",
                 &DaemonConfig::drain_timeout_ms),
      IntSetting("workers", "worker threads running the sessions", &DaemonConfig::worker_threads),
      IntSetting("inline-frames",
                 "1: the ingest thread runs a frame itself when its stream's worker has nothing to "
                 "do (one thread wake-up less); 0: every frame goes through a worker",
                 &DaemonConfig::inline_frames),
      IntSetting("prepare-fits",
                 "1: between frames, with nothing of the stream queued, make the next frame's local "
                 "fits (its output unchanged, published sooner); 0: each fit in the frame that needs it",
                 &DaemonConfig::prepare_fits),
      IntSetting("warm-lead-us",
                 "run each stream's next emission dry this long (to 1 ms more) before its next "
                 "frame is due, so that frame finds the caches warm (output unchanged); 0 = off",
                 &DaemonConfig::warm_lead_us),
      IntSetting("solve-threads", "low-priority threads running window solves",
                 &DaemonConfig::solve_threads),
      IntSetting("frame-threads-nice", "nice value of the per-frame threads (negative needs root)",
                 &DaemonConfig::frame_threads_nice),
      StringSetting("curve-secret-key",
                    "CURVE on every socket: this daemon's secret key file (mode 0600; mend keygen)",
                    &DaemonConfig::curve_secret_key_file),
      StringSetting("curve-clients",
                    "CURVE: allowed client public keys, a file (one per line) or a directory of *.pub",
                    &DaemonConfig::curve_clients),
      StringSetting("control-admin-keys",
                    "CURVE: control clients (file or directory of *.pub) that may reset streams",
                    &DaemonConfig::control_admin_keys),
      StringSetting("control-allow-reset",
                    "who may reset streams: auto (CURVE: admin keys; plain: loopback only), yes, no",
                    &DaemonConfig::control_allow_reset),
      StringSetting("log-level", "trace, debug, info, warn, error, off", &DaemonConfig::log_level),
      IntSetting("log-interval-ms", "a reject cause is logged at most once per interval",
                 &DaemonConfig::log_interval_ms),
  };
  return kSettings;
}

bool IsEndpoint(const std::string& e) {
  for (const char* scheme : {"tcp://", "ipc://", "inproc://"}) {
    std::string s(scheme);
    if (e.size() > s.size() && e.compare(0, s.size(), s) == 0) return true;
  }
  return false;
}

}  // namespace

Status DaemonConfig::Validate() const {
  struct Endpoint {
    const char* name;
    const std::string* value;
  };
  for (const Endpoint& e : {Endpoint{"ingest", &ingest_endpoint}, Endpoint{"publish", &publish_endpoint},
                            Endpoint{"control", &control_endpoint}}) {
    if (e.value->empty())
      return Status::InvalidArgument(std::string(e.name) + ": an endpoint is required (e.g. --" +
                                     e.name + " tcp://127.0.0.1:7001)");
    if (!IsEndpoint(*e.value))
      return Status::InvalidArgument(std::string(e.name) + ": '" + *e.value +
                                     "' is not a ZeroMQ endpoint (tcp://, ipc:// or inproc://)");
  }
  // (Endpoints with a wildcard port, tcp://127.0.0.1:*, each get their own.)
  auto same = [](const std::string& a, const std::string& b) {
    return a == b && a.find('*') == std::string::npos;
  };
  if (same(ingest_endpoint, publish_endpoint) || same(ingest_endpoint, control_endpoint) ||
      same(publish_endpoint, control_endpoint))
    return Status::InvalidArgument("ingest, publish and control must be three different endpoints");
  if (!(lookahead_ms >= 0 && lookahead_ms <= 60000))
    return Status::InvalidArgument("lookahead-ms: must be in [0, 60000] (got " +
                                   std::to_string(lookahead_ms) + ")");
  if (!(window_ms > 0 && window_ms <= 600000))
    return Status::InvalidArgument("window-ms: must be in (0, 600000] (got " +
                                   std::to_string(window_ms) + ")");
  if (auto m = streaming::ParseSessionMethod(method); !m.ok())
    return Status::InvalidArgument("method: " + m.status().message());
  if (late_solves != "adopt" && late_solves != "wait")
    return Status::InvalidArgument("late-solves: '" + late_solves + "' is not adopt or wait");
  if (idle_timeout_ms < 10 || idle_timeout_ms > 86400000)
    return Status::InvalidArgument("idle-timeout-ms: must be in [10, 86400000] (got " +
                                   std::to_string(idle_timeout_ms) + ")");
  if (reorder_frames < 0 || reorder_frames > 1024)
    return Status::InvalidArgument("reorder-frames: must be in [0, 1024] (got " +
                                   std::to_string(reorder_frames) + ")");
  if (max_message_bytes < 1024 || max_message_bytes > (int64_t(1) << 30))
    return Status::InvalidArgument("max-message-bytes: must be in [1024, 1073741824] (got " +
                                   std::to_string(max_message_bytes) + ")");
  if (ingest_hwm < 1) return Status::InvalidArgument("ingest-hwm: must be >= 1");
  if (publish_hwm < 1) return Status::InvalidArgument("publish-hwm: must be >= 1");
  if (publish_queue_messages < 16)
    return Status::InvalidArgument("publish-queue: must be >= 16 (got " +
                                   std::to_string(publish_queue_messages) + ")");
  if (stream_queue_frames < 16)
    return Status::InvalidArgument("stream-queue: must be >= 16 (got " +
                                   std::to_string(stream_queue_frames) + ")");
  if (warm_lead_us < 0 || warm_lead_us > 100000)
    return Status::InvalidArgument("warm-lead-us: must be in [0, 100000] (got " + std::to_string(warm_lead_us) + ")");
  if (prepare_fits != 0 && prepare_fits != 1)
    return Status::InvalidArgument("prepare-fits: must be 0 or 1 (got " + std::to_string(prepare_fits) + ")");
  if (inline_frames != 0 && inline_frames != 1)
    return Status::InvalidArgument("inline-frames: must be 0 or 1 (got " + std::to_string(inline_frames) + ")");
  if (memory_wait_ms < 0 || memory_wait_ms > 60000)
    return Status::InvalidArgument("memory-wait-ms: must be in [0, 60000] (got " +
                                   std::to_string(memory_wait_ms) + ")");
  if (overload_wait_ms < 0 || overload_wait_ms > 60000)
    return Status::InvalidArgument("overload-wait-ms: must be in [0, 60000] (got " +
                                   std::to_string(overload_wait_ms) + ")");
  if (drain_timeout_ms < 100 || drain_timeout_ms > 3600000)
    return Status::InvalidArgument("drain-timeout-ms: must be in [100, 3600000] (got " +
                                   std::to_string(drain_timeout_ms) + ")");
  if (max_memory_mb < 0 || max_memory_mb > (int64_t{1} << 30))
    return Status::InvalidArgument("max-memory-mb: must be in [0, 2^30] (0 = half the physical memory; got " +
                                   std::to_string(max_memory_mb) + ")");
  if (max_streams < 1 || max_streams > 100000)
    return Status::InvalidArgument("max-streams: must be in [1, 100000] (got " +
                                   std::to_string(max_streams) + ")");
  if (worker_threads < 1 || worker_threads > 256)
    return Status::InvalidArgument("workers: must be in [1, 256] (got " +
                                   std::to_string(worker_threads) + ")");
  if (solve_threads < 1 || solve_threads > 256)
    return Status::InvalidArgument("solve-threads: must be in [1, 256] (got " +
                                   std::to_string(solve_threads) + ")");
  if (frame_threads_nice < -20 || frame_threads_nice > 19)
    return Status::InvalidArgument("frame-threads-nice: must be in [-20, 19] (got " +
                                   std::to_string(frame_threads_nice) + ")");
  if (curve_enabled() && curve_clients.empty())
    return Status::InvalidArgument(
        "curve-clients: required with curve-secret-key (the client public keys to accept)");
  if (!curve_enabled() && !curve_clients.empty())
    return Status::InvalidArgument("curve-clients: needs curve-secret-key (the daemon's own key)");
  if (!curve_enabled() && !control_admin_keys.empty())
    return Status::InvalidArgument(
        "control-admin-keys: needs curve-secret-key (admins are told apart by their CURVE key)");
  if (curve_enabled()) {
    for (const std::string* e : {&ingest_endpoint, &publish_endpoint, &control_endpoint})
      if (e->rfind("inproc://", 0) == 0)
        return Status::InvalidArgument("curve-secret-key: '" + *e +
                                       "' is inproc://, which has no CURVE security; use tcp:// or "
                                       "ipc://");
  }
  if (control_allow_reset != "auto" && control_allow_reset != "yes" && control_allow_reset != "no")
    return Status::InvalidArgument("control-allow-reset: '" + control_allow_reset +
                                   "' is not auto, yes or no");
  static const char* kLevels[] = {"trace", "debug", "info", "warn", "error", "critical", "off"};
  bool level_ok = false;
  for (const char* l : kLevels) level_ok = level_ok || log_level == l;
  if (!level_ok)
    return Status::InvalidArgument("log-level: '" + log_level +
                                   "' is not one of trace, debug, info, warn, error, critical, off");
  if (log_interval_ms < 0)
    return Status::InvalidArgument("log-interval-ms: must be >= 0 (got " +
                                   std::to_string(log_interval_ms) + ")");
  return Status::Ok();
}

uint64_t DaemonConfig::MemoryBudgetBytes() const {
  if (max_memory_mb > 0) return static_cast<uint64_t>(max_memory_mb) << 20;
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page <= 0) return uint64_t{4} << 30;  // not known: 4 GiB
  return static_cast<uint64_t>(pages) * static_cast<uint64_t>(page) / 2;
}

Result<streaming::SessionOptions> DaemonConfig::SessionOptionsForRate(double rate_hz) const {
  streaming::SessionTiming timing;
  timing.lookahead_ms = lookahead_ms;
  timing.window_ms = window_ms;
  timing.method = method;
  return streaming::SessionOptionsFromTiming(rate_hz, timing);
}

Status SetConfigValue(const std::string& name, const std::string& value, DaemonConfig* config) {
  const std::string canonical = Canonical(name);
  for (const Setting& s : Settings()) {
    if (canonical == s.name) return s.set(canonical, value, config);
  }
  return Status::InvalidArgument("unknown setting '" + name + "' (see mendd --help)");
}

Status ApplyConfigText(const std::string& text, const std::string& file_name, DaemonConfig* config) {
  std::istringstream in(text);
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    line = Trim(line);
    if (line.empty()) continue;
    const std::string where = file_name + ":" + std::to_string(line_number) + ": ";
    const auto eq = line.find('=');
    if (eq == std::string::npos)
      return Status::InvalidArgument(where + "expected 'name = value', got '" + line + "'");
    const std::string name = Trim(line.substr(0, eq));
    const std::string value = Trim(line.substr(eq + 1));
    if (Canonical(name) == "config")
      return Status::InvalidArgument(where + "a config file cannot include another");
    if (Status s = SetConfigValue(name, value, config); !s.ok())
      return Status::InvalidArgument(where + s.message());
  }
  return Status::Ok();
}

Result<ParsedArgs> ParseDaemonArgs(const std::vector<std::string>& args) {
  ParsedArgs parsed;
  std::vector<std::pair<std::string, std::string>> flags;
  std::string config_file;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--help" || a == "-h") {
      parsed.help = true;
      continue;
    }
    if (a == "--version") {
      parsed.version = true;
      continue;
    }
    if (a.size() <= 2 || a.compare(0, 2, "--") != 0)
      return Status::InvalidArgument("unexpected argument '" + a + "' (settings are --name value)");
    std::string body = a.substr(2);
    std::string value;
    const auto eq = body.find('=');
    if (eq != std::string::npos) {
      value = body.substr(eq + 1);
      body.resize(eq);
    } else {
      if (i + 1 >= args.size())
        return Status::InvalidArgument("--" + body + ": missing value");
      value = args[++i];
    }
    if (Canonical(body) == "config") {
      config_file = value;
    } else {
      flags.emplace_back(body, value);
    }
  }
  if (parsed.help || parsed.version) return parsed;
  if (!config_file.empty()) {
    std::ifstream in(config_file);
    if (!in) return Status::NotFound("config: cannot open '" + config_file + "'");
    std::stringstream text;
    text << in.rdbuf();
    if (Status s = ApplyConfigText(text.str(), config_file, &parsed.config); !s.ok()) return s;
  }
  for (const auto& [name, value] : flags) {
    if (Status s = SetConfigValue(name, value, &parsed.config); !s.ok())
      return Status::InvalidArgument("--" + s.message());
  }
  if (Status s = parsed.config.Validate(); !s.ok()) return s;
  return parsed;
}

std::string DaemonUsage() {
  std::ostringstream o;
  o << "usage: mendd --ingest EP --publish EP --control EP [--config FILE] [--name value ...]\n\n"
       "Repairs live motion-capture streams: ingests frames (PULL), fills missing markers,\n"
       "republishes them (PUB, topic = stream id), answers status/reset requests (REP).\n\n"
       "settings (flags, or 'name = value' lines in --config FILE; flags win):\n";
  const DaemonConfig defaults;
  for (const Setting& s : Settings()) {
    const std::string show = s.show(defaults);
    const std::string name = s.name;
    o << "  --" << name << std::string(name.size() < 20 ? 20 - name.size() : 1, ' ')
      << s.help;
    if (!show.empty()) o << " (default " << show << ")";
    o << "\n";
  }
  o << "\nexit codes: 0 after SIGINT/SIGTERM drained every stream, 1 run-time failure (e.g. an\n"
       "endpoint cannot be bound), 2 bad configuration.\n";
  return o.str();
}

}  // namespace mend::server
