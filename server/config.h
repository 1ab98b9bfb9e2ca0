// DaemonConfig: every setting of mendd, from flags and an optional config file.
//
// Flags are `--name value` or `--name=value`. A config file (`--config FILE`)
// holds one `name = value` per line with the same names (without the dashes;
// `_` and `-` are interchangeable), `#` starts a comment. The file is read
// first and flags given on the command line override it. Every value is
// checked by Validate(), whose message names the bad setting, so a daemon with
// a bad configuration refuses to start (mendd exits with code 2).
//
// Thread safety: a plain value; the daemon copies it at start.
#ifndef MEND_SERVER_CONFIG_H_
#define MEND_SERVER_CONFIG_H_

#include <cstdint>
#include <string>
#include <vector>

#include "streaming/session.h"
#include "streaming/session_timing.h"
#include "streaming/status.h"

namespace mend::server {

struct DaemonConfig {
  // ZeroMQ endpoints mendd binds. Required. tcp://HOST:PORT, ipc://PATH or
  // inproc://NAME (tests).
  std::string ingest_endpoint;   // PULL: producers PUSH IngestMessage
  std::string publish_endpoint;  // PUB: [stream_id, PublishMessage]
  std::string control_endpoint;  // REP: ControlRequest / ControlReply

  // Lookahead: frame t is published once frame t + L has arrived, with
  // L = round(lookahead_ms * rate_hz / 1000) of each stream. 0 = causal.
  double lookahead_ms = 0.0;
  // History the session's models learn from, converted per stream like the
  // lookahead. Default: streaming::SessionTiming's (the same as `mend fill`).
  double window_ms = streaming::SessionTiming{}.window_ms;
  // Session method: local (default), global, hold (see streaming/session.h).
  std::string method = "local";
  // What a stream does when its background window solve is not back by the
  // frame it is due at: "adopt" (default) goes on and adopts it on arrival
  // (the per-frame path never waits; counted as late), "wait" waits for it
  // (only that stream; output then equals `mend fill --method stream`
  // whatever the load).
  std::string late_solves = "adopt";

  // A stream that sends nothing for this long is flushed and ended
  // ("idle timeout"); a later frame of the same epoch resumes it.
  int64_t idle_timeout_ms = 5000;
  // Out-of-order frames a stream may hold while waiting for a missing
  // sequence number; beyond that the missing ones are declared a gap.
  int reorder_frames = 4;

  // Transport limits.
  int64_t max_message_bytes = 1 << 20;  // ZMQ_MAXMSGSIZE on ingest: larger messages are refused
  int ingest_hwm = 10000;               // ZMQ_RCVHWM on ingest (messages)
  int publish_hwm = 10000;              // ZMQ_SNDHWM per subscriber; beyond it PUB drops for that subscriber
  int publish_queue_messages = 65536;   // bound of the queue from the workers to the publisher thread
  int stream_queue_frames = 4096;       // bound of messages waiting for a stream's worker
  // When a stream's queue is full, the ingest thread waits up to this long for
  // room (ZeroMQ then holds back every producer: a replay "as fast as the
  // daemon takes it" loses nothing). If the wait times out, the stream counts
  // as stalled and its messages are rejected "overloaded" at once until its
  // queue is half empty, so a hung stream delays the others only once.
  // 0 = reject at once.
  int64_t overload_wait_ms = 200;
  int max_streams = 256;                // descriptions beyond this many live streams are rejected
  // Memory the streams' sessions and queues may hold together
  // (server/memory_budget.h), in MiB; a stream whose session and queue would
  // take the total past it is refused (`memory_budget`). 0 = half of this
  // machine's physical memory.
  int64_t max_memory_mb = 0;
  // A stream that does not fit only because window solves of streams that
  // ended (or were reset) still hold their parts waits for them this long at
  // most before it is refused (only that stream waits).
  int64_t memory_wait_ms = 2000;

  // Shutdown: SIGINT/SIGTERM drain every stream within this long; past it
  // (a session that never returns) mendd publishes what it has and exits 1.
  int64_t drain_timeout_ms = 10000;

  // Threads.
  // 1: a frame whose stream has nothing queued or running is run by the
  // ingest thread that read it, not handed to a worker (a thread wake-up
  // less per frame: tens of microseconds at the capture rate on a VM; see
  // daemon.h, "Who runs a frame"). 0: every message goes through a worker.
  int inline_frames = 1;
  // 1: after a frame is published, with nothing more of its stream queued,
  // the next frame's local fits are made at once (streaming::Session::Prepare;
  // the output is the same to the bit), so the frame that triggers that
  // emission publishes sooner. 0: every fit runs in the frame that needs it.
  int prepare_fits = 1;
  // Microseconds before a stream's next frame is due (its last frame's
  // arrival plus one frame at the stream's rate) that the ingest thread runs
  // that frame's emission dry (streaming::Session::Warm), if nothing of the
  // stream is queued or running then: at the capture rate the frame then
  // finds its code and data in the caches. The ingest thread's wait has a
  // resolution of 1 ms, so the warm comes between this and this + 1 ms before
  // the frame. 0: no warming; at most 100000. Streams above 1000 Hz are not warmed.
  int warm_lead_us = 500;
  int worker_threads = 2;  // run the per-stream sessions (one serial queue per stream)
  int solve_threads = 1;   // run background window solves at low priority (nice 10)
  // Nice value of the per-frame threads (ingest, workers, publisher); 0 =
  // unchanged. Negative values (higher priority than the rest of the machine)
  // need CAP_SYS_NICE or root; if refused mendd warns and goes on.
  int frame_threads_nice = 0;

  // Security (docs/daemon.md, "Security"). With curve_secret_key_file set,
  // every socket (ingest, publish, control) is a CURVE server: traffic is
  // encrypted and only clients whose public key is in curve_clients (or, on
  // control, control_admin_keys) complete the handshake. Key files: see
  // server/curve_key_file.h (`mend keygen` writes them); the secret key file
  // must not be accessible by group or others. Both or neither must be set.
  std::string curve_secret_key_file;  // this daemon's secret key (OUT.key)
  std::string curve_clients;          // allowlist: a key file or a directory of *.pub
  std::string control_admin_keys;     // control clients that may reset streams (CURVE only)
  // Who may send state-changing control requests (reset a stream); status is
  // read-only and always answered. "auto" (default): with CURVE the admin
  // keys only; without CURVE anyone if the control endpoint is loopback
  // (tcp://127.x, localhost, [::1]) or ipc:// / inproc://, nobody otherwise.
  // "yes": every client that can connect. "no": nobody.
  std::string control_allow_reset = "auto";

  bool curve_enabled() const { return !curve_secret_key_file.empty(); }

  // Logging.
  std::string log_level = "info";  // trace, debug, info, warn, error, off
  int64_t log_interval_ms = 10000; // a reject cause is logged at most once per interval per stream

  // OK, or InvalidArgument naming the bad setting.
  Status Validate() const;
  // The session options of a stream at `rate_hz` (streaming/session_timing.h,
  // the mapping `mend fill --method stream` uses too).
  Result<streaming::SessionOptions> SessionOptionsForRate(double rate_hz) const;
  // max_memory_mb in bytes, 0 resolved to half the physical memory.
  uint64_t MemoryBudgetBytes() const;
};

// Outcome of parsing a command line.
struct ParsedArgs {
  DaemonConfig config;
  bool help = false;     // --help given: print DaemonUsage() and exit 0
  bool version = false;  // --version given
};

// Parses mendd's arguments (argv[0] excluded), reading --config FILE first.
// Errors name the flag, the file and line, or the setting.
Result<ParsedArgs> ParseDaemonArgs(const std::vector<std::string>& args);

// Applies the `name = value` lines of `text` (the contents of `file_name`,
// used in messages) to *config.
Status ApplyConfigText(const std::string& text, const std::string& file_name, DaemonConfig* config);

// Sets one setting by name (dashes or underscores). InvalidArgument for an
// unknown name or a malformed value.
Status SetConfigValue(const std::string& name, const std::string& value, DaemonConfig* config);

// The usage text listing every setting with its default.
std::string DaemonUsage();

}  // namespace mend::server

#endif  // MEND_SERVER_CONFIG_H_
