// Daemon: mendd's wiring. One object owns the ZeroMQ context and sockets, the
// Asio io_context with its signal_set (SIGINT, SIGTERM) and the idle sweep
// timer, and every thread:
//
//   ingest thread   reads the PULL socket, decodes each IngestMessage once
//                   (proto/codec.h), routes it to its stream's serial queue (or runs a
//                   frame itself, "Who runs a frame" below); counts
//                   what cannot be routed (malformed bytes, unknown streams)
//   worker pool     `workers` threads; each stream has its own serial queue
//                   on it (serial_queue.h), so a stream's messages run in
//                   order, one at a time, and a slow stream occupies one
//                   thread while the others go on. The queue runs the
//                   stream's StreamProcessor
//   (ingest, workers and publisher run at nice `frame_threads_nice` if set)
//   solve pool      `solve_threads` low-priority (nice 10) threads running
//                   window solves; results are adopted back on the stream's queue
//   publisher       the PUB socket: a worker sends its frame itself when the
//                   socket is free, else its publisher thread sends the
//                   queue in order (publisher.h)
//   control thread  the REP socket (control_server.h)
//   ZAP thread      with CURVE only: accepts allowlisted client keys
//                   (zap_handler.h); one request per handshake, never per frame
//   Run()'s caller  the io_context: signals, the idle sweep and the ingest
//                   watch (a new ingest thread when a frame keeps one away)
//
// Bounded everywhere: ingest RCVHWM, a per-stream queue of messages waiting
// for the stream's queue (in messages, and in bytes by the stream's share of the
// memory budget, memory_budget.h; when full the ingest thread waits up to
// overload_wait_ms, which holds back the producers; past that: rejected
// "overloaded"), the publisher queue (beyond: "publish_overflow"), PUB
// SNDHWM per subscriber, ZMQ_MAXMSGSIZE on ingest
// (a peer sending more is disconnected by ZeroMQ; it reconnects by itself).
//
// Who runs a frame (inline_frames, default on): a frame whose stream has
// nothing queued or running is run by the ingest thread that read it (it
// claims the stream's queue), not handed to a sleeping worker: on this kind of
// VM a thread woken after a frame's interval starts 70-90 us later
// (docs/cost-rounds.md), half of what mendd added at 120 Hz. The ingest thread
// gives up the socket while it runs the frame (`ingest_token_`); if a frame
// keeps it away for overload_wait_ms (a stuck session), a new ingest thread
// takes the socket over, so other streams are not held up by more than that,
// and the first one ends once its frame returns. A stream that is busy gets
// its frames queued for its worker as before, in order behind what it runs.
//
// Warming (warm_lead_us, default 500): after a stream's frame, the processor
// names the time its next frame is due less the lead (StreamSink::WarmDueAt);
// the ingest thread wakes then (its wait has a 1 ms resolution: between the
// lead and the lead + 1 ms before the frame) and, if nothing of the stream is
// queued or running, claims the stream's queue as for a frame and runs the
// next emission dry (StreamProcessor::OnWarm, streaming::Session::Warm), so
// the frame it is about to run finds its code and data in this core's caches.
// A frame that came first cancels its warm; a message waiting on the socket
// goes before any warm (a frame that arrives while one runs waits for it).
//
// Shutdown (signal or RequestStop): the ingest thread reads what is already
// queued and stops; queued window solves finish; every stream is drained
// (held frames published, StreamEnded "shutdown"); the publisher sends all it
// has; the PUB socket lingers up to 2 s so subscribers get the tail.
//
// Thread safety: Start and Run from one thread; RequestStop from any.
#ifndef MEND_SERVER_DAEMON_H_
#define MEND_SERVER_DAEMON_H_

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/thread_pool.hpp>
#include <zmq.hpp>

#include "proto/codec.h"
#include "server/config.h"
#include "server/control_server.h"
#include "server/publisher.h"
#include "server/stream_processor.h"
#include "server/zap_handler.h"
#include "streaming/status.h"

namespace mend::server {

inline constexpr const char* kDaemonVersion = "0.1.0";

class Daemon {
 public:
  explicit Daemon(DaemonConfig config, SessionFactory factory = DefaultSessionFactory());
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Binds the three endpoints and starts the threads. Unavailable naming the
  // endpoint when one cannot be bound; InvalidArgument or NotFound for a bad
  // configuration (Validate, or a CURVE key file that is missing, malformed
  // or readable by others). Endpoints with port `*` get a free
  // port; bound_*() tell which.
  Status Start();
  // Runs until SIGINT/SIGTERM (when handle_signals) or RequestStop(), then
  // drains every stream and stops all threads. `on_ready` runs once the
  // signal handlers are installed (mendd writes its --ready-file there).
  // Unavailable when the drain took longer than drain_timeout_ms (a session
  // or solve that never returns): the Daemon then holds a stuck thread and
  // must not be destroyed; the process should exit at once (std::_Exit).
  Status Run(bool handle_signals = true, const std::function<void()>& on_ready = {});
  void RequestStop();

  const std::string& bound_ingest() const { return bound_ingest_; }
  const std::string& bound_publish() const { return bound_publish_; }
  const std::string& bound_control() const { return bound_control_; }

 private:
  struct StreamEntry;
  friend struct StreamEntry;

  // Runs while this thread holds the ingest socket (ingest_token_); returns
  // when stopping, or when it ran a frame inline and another ingest thread
  // had taken the socket meanwhile.
  void IngestLoop();
  // Runs, on the calling ingest thread (the token holder), the warms that are
  // due within the wait's resolution of streams with nothing queued or
  // running (see "Warming" above), none while a message waits on the socket;
  // returns the earliest warm still to come (now, if messages came first),
  // 0 for none. *token, *leading: as for HandleIngest.
  int64_t RunDueWarms(std::unique_lock<std::mutex>* token, bool* leading);
  void StartIngestThread();
  // *token: the ingest socket's; HandleIngest may give it up to run a frame
  // and sets *leading = false if it could not take it back.
  void HandleIngest(zmq::message_t& message, proto::IngestDecoder* decoder, proto::Ingest& ingest,
                    std::unique_lock<std::mutex>* token, bool* leading);
  void ScheduleIngestWatch();
  // Runs `run()` with the ingest socket given up meanwhile (*token unlocked;
  // the watch counts the time: ingest_free_since_ns_), then takes it back;
  // false, and *leading = false, if another ingest thread took it meanwhile.
  template <typename G>
  bool RunOffSocket(std::unique_lock<std::mutex>* token, bool* leading, G&& run);
  // Posts `task`, a message holding `bytes`, to the stream's queue, waiting
  // for room as DaemonConfig::overload_wait_ms says; false when the message
  // must be rejected.
  template <typename F>
  bool PostOrWait(StreamEntry& entry, uint64_t bytes, F&& task);
  void RejectGlobal(const std::string& cause, const std::string& detail, const std::string& stream_id);
  std::shared_ptr<StreamEntry> FindStream(const std::string& id);
  std::shared_ptr<StreamEntry> CreateStream(const std::string& id);
  void ScheduleSweep();
  // Applies frame_threads_nice to the calling thread (warns once if refused).
  void RaiseFrameThread(const char* which);
  void Drain();
  // With CURVE: loads the keys, makes the three sockets CURVE servers and
  // starts the ZAP handler (before any bind). Decides who may reset.
  Status SetUpSecurity(zmq::socket_t& publish, zmq::socket_t& control);
  // Handlers::authorize of the control socket: resets per reset_access_.
  Status AuthorizeControl(const mend::v1::ControlRequest& request, const std::string& user_id);
  Status BuildStatus(const std::string& stream_id, mend::v1::StatusReply* reply);
  Result<uint64_t> ResetStream(const std::string& stream_id);

  DaemonConfig config_;
  SessionFactory factory_;
  StreamProcessorOptions processor_options_;
  int64_t start_steady_ns_ = 0;

  zmq::context_t context_;
  zmq::socket_t ingest_;
  std::unique_ptr<Publisher> publisher_;
  std::unique_ptr<ControlServer> control_;
  std::unique_ptr<ZapHandler> zap_;  // CURVE only; stopped after the sockets close

  enum class ResetAccess { kEveryone, kAdmins, kNobody };
  ResetAccess reset_access_ = ResetAccess::kNobody;
  std::set<std::string> admin_keys_;  // Z85 client keys that may reset
  std::string curve_public_key_;
  size_t curve_clients_ = 0, curve_admins_ = 0;
  RateLimiter control_log_limiter_{10'000'000'000};  // control thread only
  std::string bound_ingest_, bound_publish_, bound_control_;

  boost::asio::io_context io_;
  boost::asio::steady_timer sweep_timer_;
  boost::asio::steady_timer ingest_watch_timer_;  // with inline_frames: ScheduleIngestWatch
  boost::asio::thread_pool workers_;
  boost::asio::thread_pool solvers_;

  // Held by the thread that reads the ingest socket (the ingest thread, or the
  // one that took over from it); see "Who runs a frame".
  std::mutex ingest_token_;
  // When the ingest thread gave the socket up to run a frame; 0 while held.
  std::atomic<int64_t> ingest_free_since_ns_{0};
  std::mutex ingest_threads_mu_;
  std::condition_variable ingest_threads_cv_;
  struct IngestThread {
    std::thread thread;
    bool done = false;  // returned (ingest_threads_mu_)
  };
  // Those started and not yet joined: one that returned is joined when the
  // next one starts, the rest at Drain.
  std::vector<std::unique_ptr<IngestThread>> ingest_threads_;
  int ingest_live_ = 0;  // of them, not yet returned (ingest_threads_mu_)
  std::atomic<uint64_t> frames_run_by_ingest_{0};
  std::atomic<uint64_t> ingest_takeovers_{0};
  std::atomic<bool> stop_ingest_{false};
  bool started_ = false;
  bool drained_ = false;
  bool drain_timed_out_ = false;

  std::mutex streams_mu_;
  std::map<std::string, std::shared_ptr<StreamEntry>> streams_;

  std::mutex global_mu_;
  std::map<std::string, uint64_t> global_rejects_;
  std::atomic<uint64_t> messages_in_{0};
  std::atomic<bool> priority_warned_{false};
  RateLimiter global_log_limiter_;  // the thread holding ingest_token_ only
  RateLimiter ingest_watch_limiter_;  // Run()'s thread only
};

}  // namespace mend::server

#endif  // MEND_SERVER_DAEMON_H_
