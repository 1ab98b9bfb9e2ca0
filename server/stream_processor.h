// StreamProcessor: everything mendd does for one stream, without sockets or
// threads: the epoch state machine, the reorder/duplicate checks, the session,
// the safety net that makes "every accepted frame is published exactly once,
// in order" hold even when the session misbehaves, and the statistics.
//
// Lifecycle per stream id:
//   description (new id)        -> start epoch E: new session, publish the description
//   description, same E, same layout, active -> republished (at most 1/s) for
//                                  late subscribers; producers repeat it so a
//                                  restarted daemon learns the stream
//   description, same E, other layout        -> rejected "description_changed"
//   description, new epoch      -> flush E (publish held frames), publish
//                                  StreamEnded("new epoch"), start the new epoch
//   frame of E                  -> checked (epoch, marker count), sequenced
//                                  (sequencer.h), pushed to the session; what
//                                  the session releases is published
//   end of E                    -> flush, StreamEnded("end of stream"); later
//                                  frames of E are rejected "after_end" until
//                                  a description restarts the stream
//   idle (OnIdleCheck)          -> flush, StreamEnded("idle timeout"); a later
//                                  frame of E resumes with a fresh session
//   shutdown                    -> flush, StreamEnded("shutdown")
// Rejections are counted per cause in the metrics (stream_metrics.h lists
// the causes) and logged at most once per log interval per cause.
//
// Safety net: every frame handed to the session is also kept here until the
// session releases it. If the session throws, or releases frames out of
// order, or a frame of the wrong shape, the frames it owed are published
// unrepaired (observed values kept, missing markers unrecoverable,
// deadline_missed set), counted as "session_error", and the session is
// replaced by a fresh one.
//
// Window solves: after each push the processor takes the session's due
// window solve, if any, and hands it to the sink as a SolveTicket (the sink
// runs it elsewhere, marks it done and calls OnSolveDone on this processor's
// queue). A solve returning after its session was replaced is discarded.
// A solve still running when its session is dropped keeps its part of the
// memory budget until it finishes (SolveTicket::memory, a lingering hold
// given back by MarkDone); a session, of this stream or another, that does
// not fit until such parts are back waits for them
// (StreamProcessorOptions::memory_wait_ns).
// With wait_for_late_solves, a stream whose solve is not back by the frame it
// is due at waits for it before pushing that frame (only that stream waits),
// which makes the output a pure function of the input, equal to `mend fill`
// (streaming::FillByStreaming); otherwise the per-frame path never waits and a
// late solve is adopted when it arrives (counted as late).
//
// Thread safety: none; one serial queue (server/serial_queue.h) owns a processor. The metrics object is
// shared and thread safe. The sink is called from the owning queue's tasks.
#ifndef MEND_SERVER_STREAM_PROCESSOR_H_
#define MEND_SERVER_STREAM_PROCESSOR_H_

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "server/ingested_frame.h"
#include "server/memory_budget.h"
#include "server/outbound.h"
#include "server/rate_limiter.h"
#include "server/sequencer.h"
#include "server/stream_metrics.h"
#include "streaming/motion.h"
#include "streaming/session.h"
#include "streaming/status.h"

namespace mend::server {

// One background window solve in flight. The sink's worker runs job->Run(),
// then calls MarkDone(); the processor adopts it once (OnSolveDone, or
// earlier when it waits for a late one).
struct SolveTicket {
  std::unique_ptr<streaming::WindowSolveJob> job;
  uint64_t generation = 0;  // the session it belongs to
  uint64_t adopt_at = 0;    // session frames pushed when it is due
  bool failed = false;      // Run() threw: nothing to adopt
  // Set when its session is dropped while it runs (KeepWhileRunning): the
  // budget's share its window and working memory keep until it finishes.
  MemoryHold memory;

  // The solve's thread, once Run() returned. A solve whose session was
  // dropped meanwhile frees its job and gives its share back here, at once:
  // nothing will adopt it, and a stream waiting for memory
  // (MemoryBudget::ReserveWaiting) need not wait for the processor's queue.
  void MarkDone() {
    MemoryHold freed;  // declared first, so destroyed after the job
    std::unique_ptr<streaming::WindowSolveJob> gone;
    {
      std::lock_guard lock(mu);
      done = true;
      if (dropped) {
        gone = std::move(job);
        freed = std::move(memory);
      }
    }
    cv.notify_all();
  }
  // Whether its session was dropped (a solve not started yet need not run).
  bool Dropped() {
    std::lock_guard lock(mu);
    return dropped;
  }
  // The processor's queue, dropping the session while this solve may still
  // run: a running solve keeps `bytes` of `budget` (a lingering hold) until
  // MarkDone; a finished one frees its job now and keeps nothing. Whether it
  // kept them (if not, the caller gives them back with the session's share).
  bool KeepWhileRunning(std::shared_ptr<MemoryBudget> budget, uint64_t bytes) {
    std::unique_ptr<streaming::WindowSolveJob> gone;
    std::lock_guard lock(mu);
    if (done) {
      gone = std::move(job);
      return false;
    }
    memory = MemoryHold(std::move(budget), bytes, MemoryHold::Kind::kLingering);
    dropped = true;
    return true;
  }
  void WaitDone() {
    std::unique_lock lock(mu);
    cv.wait(lock, [&] { return done; });
  }
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  bool dropped = false;  // its session is gone (under mu)
  bool taken = false;  // adopted or discarded (processor's queue only)
};

// Where a processor's output goes.
class StreamSink {
 public:
  virtual ~StreamSink() = default;
  // Hands a message to the publisher (sent at once when the socket is free,
  // else queued); false when the queue is full (the message is dropped and
  // the processor counts it). Never blocks.
  virtual bool Publish(OutboundMessage message) = 0;
  // Runs ticket->job->Run() off this thread (setting ticket->failed if it
  // throws), then ticket->MarkDone(), then OnSolveDone(ticket) on the
  // processor's queue.
  virtual void SubmitSolve(std::shared_ptr<SolveTicket> ticket) = 0;
  // The bound in bytes of the stream's queue of messages (its part of the
  // stream's memory budget share; 0 while it has no session): the queue may
  // hold that much, plus kQueueFloorBytes (memory_budget.h).
  virtual void SetQueueShareBytes(uint64_t /*bytes*/) {}
  // A message of the stream waits in its queue (then the processor does not
  // prepare the next frame's work ahead: that frame is about to run anyway).
  virtual bool MoreQueued() const { return false; }
  // The processor would have OnWarm called at this steady-clock time (ns),
  // by the thread likeliest to run its next frame; 0: no warm due (a frame
  // came, or the stream has no session). The last call counts.
  virtual void WarmDueAt(int64_t /*steady_ns*/) {}
};

using SessionFactory = std::function<Result<std::unique_ptr<streaming::Session>>(
    const streaming::StreamInfo&, const streaming::SessionOptions&)>;

// The real engine: streaming::Session::Create.
SessionFactory DefaultSessionFactory();

struct StreamProcessorOptions {
  int reorder_frames = 4;
  int64_t idle_timeout_ns = 5'000'000'000;
  int64_t log_interval_ns = 10'000'000'000;
  // See "Window solves" above. Default false: the per-frame path never waits.
  bool wait_for_late_solves = false;
  // Session options for a stream of this rate (DaemonConfig::SessionOptionsForRate).
  std::function<Result<streaming::SessionOptions>(double rate_hz)> session_options;
  // Shared by every stream of a daemon: a session is started only if its
  // streaming::SessionMemoryBytes fits (else the description is rejected
  // `memory_budget`), and gives it back when dropped. Null = no limit.
  std::shared_ptr<MemoryBudget> memory_budget;
  // A session that does not fit only because window solves of dropped
  // sessions still hold their parts (this stream's own, after a reset, or
  // another's) waits for them this long at most (MemoryBudget::ReserveWaiting;
  // only this stream waits), then is refused.
  int64_t memory_wait_ns = 2'000'000'000;
  // Messages the stream's queue may hold (the daemon's --stream-queue): their
  // bytes at the stream's marker count (QueueMemoryBytes) are reserved with
  // the session and given to the sink (SetQueueShareBytes). 0 = none.
  int queue_frames = 0;
  // After a frame's output is handed to the sink, with nothing more queued
  // (StreamSink::MoreQueued): streaming::Session::Prepare, the next frame's
  // local fits made now (DaemonConfig::prepare_fits).
  bool prepare_fits = false;
  // After a frame of a stream at a known rate of at most 1000 Hz: the time
  // to warm its session (OnWarm, streaming::Session::Warm) is handed to the
  // sink (StreamSink::WarmDueAt), this long before the next frame is due.
  // 0: none (DaemonConfig::warm_lead_us).
  int64_t warm_lead_ns = 0;
};

// A stream's share of the memory budget: its session's most
// (streaming::SessionMemoryBytes), the frames the processor holds besides
// (the reorder buffer, and the copies it keeps until the session releases
// them: reorder + lookahead + 1 frames) and its queue's bound
// (QueueMemoryBytes of options.queue_frames frames), `queue` of the total.
struct StreamMemoryShare {
  uint64_t total = 0;
  uint64_t queue = 0;
};
StreamMemoryShare MemoryShareOf(int markers, const streaming::SessionOptions& session,
                                const StreamProcessorOptions& options);

struct IngestedDescription {
  streaming::StreamInfo info;
  uint64_t epoch = 0;
};

class StreamProcessor {
 public:
  StreamProcessor(std::string stream_id, StreamProcessorOptions options, SessionFactory factory,
                  StreamSink* sink, std::shared_ptr<StreamMetrics> metrics);
  ~StreamProcessor();
  StreamProcessor(const StreamProcessor&) = delete;
  StreamProcessor& operator=(const StreamProcessor&) = delete;

  // `now_ns` is a monotonic clock (idle timeouts and log intervals).
  void OnDescription(const IngestedDescription& description, int64_t now_ns);
  void OnFrame(IngestedFrame frame, int64_t now_ns);
  void OnEnd(uint64_t epoch, uint64_t last_sequence, int64_t now_ns);
  void OnIdleCheck(int64_t now_ns);
  // Publishes held frames and restarts the session (fresh model); returns
  // the number of frames flushed.
  uint64_t OnReset(int64_t now_ns);
  void OnShutdown(int64_t now_ns);
  void OnSolveDone(const std::shared_ptr<SolveTicket>& ticket);
  // When the warm the processor asked for (StreamSink::WarmDueAt) is due:
  // streaming::Session::Warm, if the stream is active and nothing of it is
  // queued (a frame that is queued is about to run anyway).
  void OnWarm(int64_t now_ns);

  const std::string& stream_id() const { return stream_id_; }
  StreamState state() const { return state_; }
  bool has_description() const { return info_ != nullptr; }
  uint64_t epoch() const { return epoch_; }
  const std::shared_ptr<StreamMetrics>& metrics() const { return metrics_; }

 private:
  struct Deltas;  // statistics gathered during one call, applied under one lock

  bool StartEpoch(const IngestedDescription& d, int64_t now_ns, Deltas* deltas);
  bool StartSession(int64_t now_ns, Deltas* deltas);
  void RetireSession();  // drops the session, keeping its counters in the totals
  // Drops the session as RetireSession does, and returns its share of the
  // memory budget, less what a window solve still running keeps (its
  // ticket's lingering MemoryHold, given back when the solve finishes).
  uint64_t DropSession();
  void PublishDescription(int64_t now_ns);
  // Flushes the sequencer and the session, enters `next` (kEnded, kIdle, or
  // kActive when a new epoch follows at once), applies `deltas` to the metrics
  // and clears them, and only then publishes StreamEnded(reason): a client
  // that has seen the end finds the stream ended in the status, and a new
  // stream can take its place in a full stream table.
  void EndEpoch(const std::string& reason, StreamState next, int64_t now_ns, Deltas* deltas,
                const uint64_t* last_sequence = nullptr);
  // Pushes released frames into the session and publishes what comes out.
  void Feed(std::vector<IngestedFrame>* released, int64_t now_ns, Deltas* deltas);
  void FeedOne(IngestedFrame frame, int64_t now_ns, Deltas* deltas);
  // After the frames an OnFrame released: Session::Prepare when
  // options_.prepare_fits and nothing more of the stream is queued.
  void PrepareNext(int64_t now_ns, Deltas* deltas);
  // After PrepareNext: asks the sink for a warm options_.warm_lead_ns before
  // the next frame is due, one frame at the stream's rate after `arrived_ns`.
  void ScheduleWarm(int64_t arrived_ns);
  void FlushSession(int64_t now_ns, Deltas* deltas);
  // `release_receive_ns`: the receive time of the frame whose push released
  // `ready` (0: an end, reset or shutdown did).
  void Emit(std::vector<streaming::RepairedFrame>* ready, int64_t fill_ns, int64_t release_receive_ns,
            int64_t now_ns, Deltas* deltas);
  void PublishFrame(streaming::RepairedFrame frame, const IngestedFrame& source, int64_t fill_ns,
                    int64_t release_receive_ns, Deltas* deltas);
  void PublishRaw(const IngestedFrame& source, Deltas* deltas);
  // The session failed: publish what it owed raw, and replace it.
  void SessionFailed(const std::string& what, int64_t now_ns, Deltas* deltas);
  void Reject(const std::string& cause, const std::string& detail, int64_t now_ns, Deltas* deltas);
  void TakeSolve();
  // Adopts the ticket into the current session (once), if it is its own.
  void Adopt(SolveTicket& ticket, int64_t now_ns, Deltas* deltas);
  void Apply(Deltas* deltas);

  std::string stream_id_;
  StreamProcessorOptions options_;
  SessionFactory factory_;
  StreamSink* sink_;
  std::shared_ptr<StreamMetrics> metrics_;

  std::shared_ptr<const streaming::StreamInfo> info_;
  streaming::SessionOptions session_options_;
  uint64_t epoch_ = 0;
  StreamState state_ = StreamState::kEnded;
  std::unique_ptr<streaming::Session> session_;
  uint64_t session_bytes_ = 0;  // what session_ and the queue hold of options_.memory_budget
  uint64_t queue_bytes_ = 0;    // the queue's bound (QueueMemoryBytes; in session_bytes_ with a budget)
  uint64_t solve_bytes_ = 0;    // of session_bytes_, a running window solve's (WindowSolveMemoryBytes)
  uint64_t generation_ = 0;  // incremented per session created
  uint64_t session_pushed_ = 0;  // frames pushed into the current session
  std::shared_ptr<SolveTicket> solve_in_flight_;
  Sequencer sequencer_;
  std::deque<IngestedFrame> in_session_;  // pushed to the session, not yet released
  std::vector<IngestedFrame> released_;   // scratch
  std::vector<streaming::RepairedFrame> ready_;  // scratch
  uint64_t frames_published_epoch_ = 0;
  bool have_last_capture_ = false;
  int64_t last_capture_time_ns_ = 0;
  int64_t last_activity_ns_ = 0;
  int64_t last_description_publish_ns_ = 0;
  static constexpr int64_t kRepublishDescriptionNs = 1'000'000'000;
  // Session counters of replaced sessions, so totals survive a restart.
  uint64_t solves_before_ = 0;
  uint64_t solves_late_before_ = 0;
  uint64_t prepared_before_ = 0, prepared_taken_before_ = 0, warms_before_ = 0;
  uint64_t prepared_return_before_ = 0, prepared_return_taken_before_ = 0;
  uint64_t invalid_before_ = 0;
  uint64_t decoder_invalid_ = 0;
  RateLimiter log_limiter_;
};

}  // namespace mend::server

#endif  // MEND_SERVER_STREAM_PROCESSOR_H_
