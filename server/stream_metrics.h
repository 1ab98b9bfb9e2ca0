// StreamMetrics: the statistics of one stream, shared between the threads
// that touch the stream: whichever runs its serial queue's tasks, a worker or
// the ingest thread (frames in, fills, rejects, gaps), the ingest thread
// (rejects before the queue: "overloaded"), whichever thread sends its
// messages (the one that ran the frame, or the publisher thread when the
// socket is busy: frames out, added latency) and the control thread
// (reads a snapshot). Every access takes one uncontended mutex; writers batch their
// updates so a frame costs one lock per thread it crosses.
//
// Reject causes (RejectCount.cause in the status reply). Frames counted under
// a cause marked "dropped" never reach the session and are not in frames_in;
// the others are notices about frames that were still published.
//   duplicate            dropped: sequence already accepted
//   too_late             dropped: sequence already declared a gap
//   wrong_epoch          dropped: frame or end of another epoch than the current description
//   marker_count         dropped: positions/observed/residuals disagree with the stream's markers
//   after_end            dropped: frame after the producer's EndOfStream (send a description to restart)
//   description_changed  dropped description: same epoch, different markers or rate
//   bad_description      dropped description: no markers, bad rate, or the session refused it
//   overloaded           dropped: the stream's worker queue was full (stream_queue_frames)
//   publish_overflow     dropped after repair: the publisher queue was full (publish_queue_messages)
//   session_error        notice: the session threw or broke its contract; the frame was
//                        published unrepaired (observed values, missing as unrecoverable,
//                        deadline_missed set) and the session was restarted
//   time_backwards       notice: capture time lower than the previous frame's
//
// Thread safety: all members are safe to call from any thread.
#ifndef MEND_SERVER_STREAM_METRICS_H_
#define MEND_SERVER_STREAM_METRICS_H_

#include <cstdint>
#include <map>
#include <mutex>
#include <string>

#include "server/latency_histogram.h"

namespace mend::server {

struct LatencyPercentiles {
  uint64_t count = 0;
  int64_t p50_ns = 0;
  int64_t p99_ns = 0;
  int64_t p999_ns = 0;
  int64_t max_ns = 0;
  static LatencyPercentiles Of(const LatencyHistogram& h);
};

enum class StreamState { kActive, kIdle, kEnded };
const char* StreamStateName(StreamState s);

// What the stream's queue, ingest and sending threads write; what status reads.
struct StreamStatsSnapshot {
  std::string stream_id;
  uint64_t epoch = 0;
  uint64_t epochs = 0;  // descriptions that started an epoch (1 + restarts)
  int markers = 0;
  double rate_hz = 0.0;
  int lookahead_frames = 0;
  StreamState state = StreamState::kActive;

  uint64_t frames_in = 0;       // accepted into the stream (after reorder checks)
  uint64_t frames_out = 0;      // sent on the publish socket
  uint64_t frames_pending = 0;  // in - out - publish_overflow: held for reordering or
                                // lookahead, or queued to publish (computed by Snapshot)
  uint64_t markers_filled = 0;
  uint64_t markers_predicted = 0;
  uint64_t markers_unrecoverable = 0;
  uint64_t invalid_values = 0;
  uint64_t sequence_gaps = 0;      // frames skipped by the producer (sum of gap sizes)
  uint64_t sequence_gap_count = 0; // number of gaps
  uint64_t deadline_missed = 0;
  std::map<std::string, uint64_t> rejects;
  LatencyPercentiles added_latency;  // publish - receive inside mendd (the lookahead included)
  LatencyPercentiles release_latency;  // publish - receive of the frame that released it
  int model_rank = 0;
  uint64_t solves = 0;          // window solves adopted
  uint64_t solves_late = 0;
  uint64_t prepared_fits = 0;        // fits made between frames (--prepare-fits) ...
  uint64_t prepared_fits_taken = 0;  // ... and those the next frame took
  uint64_t prepared_return_fits = 0;        // fits made between frames for a gap's return on the next frame ...
  uint64_t prepared_return_fits_taken = 0;  // ... and those the next frame took
  uint64_t warms = 0;                // dry runs of the next emission (--warm-lead-us)
  uint64_t memory_bytes = 0;    // the stream's share of the memory budget (0: no session)
  uint64_t queue_memory_bytes = 0;  // of which its queue's
  uint64_t queue_bytes = 0;     // waiting in its queue now (set by the daemon's status)
};

inline uint64_t RejectsOf(const StreamStatsSnapshot& s, const std::string& cause) {
  auto it = s.rejects.find(cause);
  return it == s.rejects.end() ? 0 : it->second;
}

class StreamMetrics {
 public:
  explicit StreamMetrics(std::string stream_id) { data_.stream_id = std::move(stream_id); }

  // Runs f(StreamStatsSnapshot&) under the lock.
  template <typename F>
  void Update(F&& f) {
    std::lock_guard lock(mu_);
    f(data_);
  }
  void AddReject(const std::string& cause, uint64_t n = 1) {
    std::lock_guard lock(mu_);
    data_.rejects[cause] += n;
  }
  // The sending thread: one frame sent, `added_ns` after it was received and
  // `release_ns` after the frame that released it was (< 0: released by an
  // end, reset or shutdown; not recorded).
  void RecordPublished(int64_t added_ns, int64_t release_ns = -1) {
    std::lock_guard lock(mu_);
    ++data_.frames_out;
    latency_.Record(added_ns);
    if (release_ns >= 0) release_latency_.Record(release_ns);
  }
  StreamStatsSnapshot Snapshot() const {
    std::lock_guard lock(mu_);
    StreamStatsSnapshot s = data_;
    s.added_latency = LatencyPercentiles::Of(latency_);
    s.release_latency = LatencyPercentiles::Of(release_latency_);
    const uint64_t gone = s.frames_out + RejectsOf(s, "publish_overflow");
    s.frames_pending = s.frames_in > gone ? s.frames_in - gone : 0;
    return s;
  }

 private:
  mutable std::mutex mu_;
  StreamStatsSnapshot data_;
  LatencyHistogram latency_;
  LatencyHistogram release_latency_;
};

}  // namespace mend::server

#endif  // MEND_SERVER_STREAM_METRICS_H_
