#include "server/stream_processor.h"

#include <algorithm>
#include <chrono>
#include <exception>
#include <utility>

#include <spdlog/spdlog.h>

#include "server/clock.h"

namespace mend::server {
namespace {

bool SameLayout(const streaming::StreamInfo& a, const streaming::StreamInfo& b) {
  return a.labels == b.labels && a.rate_hz == b.rate_hz;
}

}  // namespace

SessionFactory DefaultSessionFactory() {
  return [](const streaming::StreamInfo& info, const streaming::SessionOptions& options) {
    return streaming::Session::Create(info, options);
  };
}

StreamMemoryShare MemoryShareOf(int markers, const streaming::SessionOptions& session,
                                const StreamProcessorOptions& options) {
  StreamMemoryShare share;
  share.queue = QueueMemoryBytes(markers, options.queue_frames);
  const int held = std::max(0, options.reorder_frames) + std::max(0, session.lookahead_frames) + 1;
  share.total =
      streaming::SessionMemoryBytes(markers, session) + QueueMemoryBytes(markers, held) + share.queue;
  return share;
}

struct StreamProcessor::Deltas {
  uint64_t frames_in = 0;
  uint64_t filled = 0;
  uint64_t predicted = 0;
  uint64_t unrecoverable = 0;
  uint64_t deadline_missed = 0;
  uint64_t invalid_values = 0;  // made missing by the decoder
  std::vector<std::pair<std::string, uint64_t>> rejects;
  bool epoch_started = false;

  void AddReject(const std::string& cause) {
    for (auto& [c, n] : rejects) {
      if (c == cause) {
        ++n;
        return;
      }
    }
    rejects.emplace_back(cause, 1);
  }
};

StreamProcessor::StreamProcessor(std::string stream_id, StreamProcessorOptions options,
                                 SessionFactory factory, StreamSink* sink,
                                 std::shared_ptr<StreamMetrics> metrics)
    : stream_id_(std::move(stream_id)),
      options_(std::move(options)),
      factory_(std::move(factory)),
      sink_(sink),
      metrics_(std::move(metrics)),
      sequencer_(options_.reorder_frames),
      log_limiter_(options_.log_interval_ns) {}

StreamProcessor::~StreamProcessor() {
  const uint64_t share = DropSession();
  if (options_.memory_budget) options_.memory_budget->Release(share);
}

void StreamProcessor::OnDescription(const IngestedDescription& d, int64_t now_ns) {
  Deltas deltas;
  last_activity_ns_ = now_ns;
  if (d.info.marker_count() < 1 || !(d.info.rate_hz > 0)) {
    Reject("bad_description", "description with no markers or a rate <= 0", now_ns, &deltas);
  } else if (info_ == nullptr) {
    StartEpoch(d, now_ns, &deltas);
  } else if (d.epoch != epoch_) {
    if (state_ == StreamState::kActive) {
      spdlog::info("stream '{}': new epoch {} replaces epoch {} (producer restarted)", stream_id_,
                   d.epoch, epoch_);
      // The stream stays active in the status while the new epoch starts, so
      // a full stream table never forgets it in between.
      EndEpoch("new epoch", StreamState::kActive, now_ns, &deltas);
    }
    if (!StartEpoch(d, now_ns, &deltas)) state_ = StreamState::kEnded;
  } else if (!SameLayout(d.info, *info_)) {
    if (state_ == StreamState::kEnded) {
      StartEpoch(d, now_ns, &deltas);
    } else {
      Reject("description_changed",
             "description of epoch " + std::to_string(d.epoch) + " changes the markers or the rate (" +
                 std::to_string(info_->marker_count()) + " -> " +
                 std::to_string(d.info.marker_count()) + " markers); send a new epoch",
             now_ns, &deltas);
    }
  } else if (state_ == StreamState::kIdle) {
    if (StartSession(now_ns, &deltas)) {
      spdlog::info("stream '{}': resumed epoch {} after idle timeout", stream_id_, epoch_);
      PublishDescription(now_ns);
    }
  } else if (state_ == StreamState::kEnded) {
    StartEpoch(d, now_ns, &deltas);
  } else if (now_ns - last_description_publish_ns_ >= kRepublishDescriptionNs) {
    // An active stream's description repeated (producers repeat it so a
    // restarted daemon learns the stream): pass it on, at most once a second,
    // so subscribers that joined late learn the labels too.
    PublishDescription(now_ns);
  }
  Apply(&deltas);
}

bool StreamProcessor::StartEpoch(const IngestedDescription& d, int64_t now_ns, Deltas* deltas) {
  auto options = options_.session_options ? options_.session_options(d.info.rate_hz)
                                          : Result<streaming::SessionOptions>(
                                                streaming::SessionOptions{});
  if (!options.ok()) {
    Reject("bad_description", "no session options for rate " + std::to_string(d.info.rate_hz) +
                                  " Hz: " + options.status().message(),
           now_ns, deltas);
    return false;
  }
  auto info = std::make_shared<streaming::StreamInfo>(d.info);
  info->stream_id = stream_id_;
  auto previous_info = std::move(info_);
  const auto previous_options = session_options_;
  info_ = std::move(info);
  session_options_ = *options;
  if (!StartSession(now_ns, deltas)) {
    info_ = std::move(previous_info);
    session_options_ = previous_options;
    return false;
  }
  epoch_ = d.epoch;
  sequencer_.Reset();
  have_last_capture_ = false;
  frames_published_epoch_ = 0;
  deltas->epoch_started = true;
  spdlog::info("stream '{}': started epoch {} ({} markers at {} Hz, lookahead {} frames, window {} frames)",
               stream_id_, epoch_, info_->marker_count(), info_->rate_hz,
               session_options_.lookahead_frames, session_options_.window_frames);
  PublishDescription(now_ns);
  return true;
}

uint64_t StreamProcessor::DropSession() {
  uint64_t share = std::exchange(session_bytes_, 0);
  queue_bytes_ = 0;
  if (solve_in_flight_ && options_.memory_budget) {
    // Its job holds the window it was given until it finishes.
    const uint64_t keep = std::min(share, solve_bytes_);
    if (solve_in_flight_->KeepWhileRunning(options_.memory_budget, keep)) share -= keep;
  }
  solve_in_flight_.reset();
  session_pushed_ = 0;
  if (session_) {
    const auto& c = session_->counters();
    solves_before_ += c.solves_adopted;
    solves_late_before_ += c.solves_late;
    prepared_before_ += c.prepared_fits;
    prepared_taken_before_ += c.prepared_fits_taken;
    prepared_return_before_ += c.prepared_return_fits;
    prepared_return_taken_before_ += c.prepared_return_fits_taken;
    warms_before_ += c.warms;
    invalid_before_ += c.invalid_values;
    session_.reset();
  }
  ++generation_;
  return share;
}

void StreamProcessor::RetireSession() {
  const uint64_t share = DropSession();
  if (options_.memory_budget) options_.memory_budget->Release(share);
  sink_->SetQueueShareBytes(0);
}

bool StreamProcessor::StartSession(int64_t now_ns, Deltas* deltas) {
  // The old session's share passes to the new one (a reset or a replaced
  // session of the same stream needs what it held, and another stream must
  // not take it in between); only the difference is reserved or given back.
  const uint64_t held = DropSession();
  const int markers = info_->marker_count();
  const StreamMemoryShare share = MemoryShareOf(markers, session_options_, options_);
  const uint64_t bytes = share.total, queue = share.queue;
  auto refuse = [&](const std::string& cause, const std::string& detail) {
    sink_->SetQueueShareBytes(0);
    Reject(cause, detail, now_ns, deltas);
    state_ = StreamState::kEnded;
    return false;
  };
  if (MemoryBudget* budget = options_.memory_budget.get()) {
    const double mib = 1024.0 * 1024.0;
    bool fits = bytes <= held;
    if (fits) {
      budget->Release(held - bytes);
    } else if (!(fits = budget->TryReserve(bytes - held)) && budget->lingering() > 0) {
      // Said once per attempt (a description repeated every second tries
      // again): a stream that waits here has no epoch yet, and the status
      // alone would not say why.
      spdlog::info("stream '{}': waiting up to {} ms for memory: it needs {:.1f} MiB, and of the {:.1f} MiB "
                   "the streams hold, window solves of dropped sessions hold {:.1f} until they finish",
                   stream_id_, options_.memory_wait_ns / 1'000'000, (bytes - held) / mib,
                   budget->reserved() / mib, budget->lingering() / mib);
      fits = budget->ReserveWaiting(bytes - held, std::chrono::nanoseconds(options_.memory_wait_ns));
    }
    if (!fits) {
      budget->Release(held);
      return refuse("memory_budget",
                    fmt::format("a stream of {} markers with a window of {} frames needs about {:.1f} "
                                "MiB ({:.1f} for its queue of {} frames), and the streams hold {:.1f} of "
                                "the {:.1f} MiB allowed (--max-memory-mb); stream refused",
                                markers, session_options_.window_frames, bytes / mib, queue / mib,
                                options_.queue_frames, budget->reserved() / mib, budget->limit() / mib));
    }
  }
  Result<std::unique_ptr<streaming::Session>> made = Status::Internal("no session factory");
  try {
    if (factory_) made = factory_(*info_, session_options_);
  } catch (const std::exception& e) {
    made = Status::Internal(std::string("session factory threw: ") + e.what());
  } catch (...) {
    made = Status::Internal("session factory threw");
  }
  if (!made.ok()) {
    if (options_.memory_budget) options_.memory_budget->Release(bytes);
    return refuse("bad_description", "the session refused the stream: " + made.status().ToString());
  }
  session_ = std::move(made).value();
  queue_bytes_ = queue;  // the queue's bound, with or without a budget
  if (options_.memory_budget) {
    session_bytes_ = bytes;
    solve_bytes_ = streaming::WindowSolveMemoryBytes(markers, session_options_);
  }
  sink_->SetQueueShareBytes(queue_bytes_);
  state_ = StreamState::kActive;
  return true;
}

void StreamProcessor::PublishDescription(int64_t now_ns) {
  last_description_publish_ns_ = now_ns;
  OutboundMessage m;
  m.kind = OutboundMessage::Kind::kDescription;
  m.stream_id = stream_id_;
  m.epoch = epoch_;
  m.metrics = metrics_;
  m.info = info_;
  if (!sink_->Publish(std::move(m))) metrics_->AddReject("publish_overflow");
}

void StreamProcessor::OnFrame(IngestedFrame frame, int64_t now_ns) {
  Deltas deltas;
  last_activity_ns_ = now_ns;
  if (options_.warm_lead_ns > 0) sink_->WarmDueAt(0);  // this frame came: no warm is due for it
  const int markers = info_ ? info_->marker_count() : 0;
  if (info_ == nullptr) {
    Reject("unknown_stream", "frame before the stream's description", now_ns, &deltas);
  } else if (frame.epoch != epoch_) {
    Reject("wrong_epoch",
           "frame of epoch " + std::to_string(frame.epoch) + " while the stream is in epoch " +
               std::to_string(epoch_),
           now_ns, &deltas);
  } else if (state_ == StreamState::kEnded) {
    Reject("after_end", "frame after the end of epoch " + std::to_string(epoch_), now_ns, &deltas);
  } else if (frame.frame.marker_count() != markers ||
             frame.frame.position_mm.size() != 3 * static_cast<Eigen::Index>(markers) ||
             (frame.frame.residual_mm.size() != 0 && frame.frame.residual_mm.size() != markers)) {
    Reject("marker_count",
           "frame " + std::to_string(frame.frame.sequence) + " has " +
               std::to_string(frame.frame.marker_count()) + " markers and " +
               std::to_string(frame.frame.position_mm.size()) + " coordinates; the stream has " +
               std::to_string(markers) + " markers",
           now_ns, &deltas);
  } else {
    bool ready = true;
    if (state_ == StreamState::kIdle) {
      ready = StartSession(now_ns, &deltas);
      if (ready) {
        spdlog::info("stream '{}': resumed epoch {} after idle timeout", stream_id_, epoch_);
        PublishDescription(now_ns);
      }
    }
    if (ready) {
      const uint64_t sequence = frame.frame.sequence;
      const int invalid_values = frame.invalid_values;
      released_.clear();
      const SequenceVerdict verdict = sequencer_.Offer(std::move(frame), &released_);
      if (verdict == SequenceVerdict::kAccepted) {
        ++deltas.frames_in;
        deltas.invalid_values += static_cast<uint64_t>(invalid_values);
        uint64_t suppressed = 0;
        if (invalid_values > 0 && log_limiter_.Allow("invalid_values", now_ns, &suppressed)) {
          spdlog::warn("stream '{}': frame {}: {} markers with a NaN, infinite or out-of-range "
                       "coordinate treated as missing (invalid_values){}",
                       stream_id_, sequence, invalid_values,
                       suppressed ? fmt::format(" ({} more frames since the last report)", suppressed)
                                  : std::string());
        }
      } else {
        Reject(SequenceVerdictName(verdict),
               "frame " + std::to_string(sequence) + " (expected " +
                   std::to_string(sequencer_.next()) + ")",
               now_ns, &deltas);
      }
      Feed(&released_, now_ns, &deltas);
      PrepareNext(now_ns, &deltas);
      ScheduleWarm(now_ns);
    }
  }
  Apply(&deltas);
}

void StreamProcessor::PrepareNext(int64_t now_ns, Deltas* deltas) {
  if (!options_.prepare_fits || !session_ || state_ != StreamState::kActive || sink_->MoreQueued()) return;
  try {
    session_->Prepare();
  } catch (const std::exception& e) {
    SessionFailed(std::string("Prepare threw: ") + e.what(), now_ns, deltas);
  } catch (...) {
    SessionFailed("Prepare threw", now_ns, deltas);
  }
}

void StreamProcessor::ScheduleWarm(int64_t arrived_ns) {
  if (options_.warm_lead_ns <= 0 || !session_ || state_ != StreamState::kActive || !info_ ||
      !(info_->rate_hz > 0.0 && info_->rate_hz <= 1000.0) || sink_->MoreQueued())
    return;
  const int64_t period_ns = static_cast<int64_t>(1e9 / info_->rate_hz);
  if (period_ns <= options_.warm_lead_ns) return;
  sink_->WarmDueAt(arrived_ns + period_ns - options_.warm_lead_ns);
}

void StreamProcessor::OnWarm(int64_t now_ns) {
  if (!session_ || state_ != StreamState::kActive || sink_->MoreQueued()) return;
  Deltas deltas;
  try {
    session_->Warm();
  } catch (const std::exception& e) {
    SessionFailed(std::string("Warm threw: ") + e.what(), now_ns, &deltas);
  } catch (...) {
    SessionFailed("Warm threw", now_ns, &deltas);
  }
  Apply(&deltas);
}

void StreamProcessor::OnEnd(uint64_t epoch, uint64_t last_sequence, int64_t now_ns) {
  Deltas deltas;
  last_activity_ns_ = now_ns;
  if (info_ == nullptr) {
    Reject("unknown_stream", "end of stream before the stream's description", now_ns, &deltas);
  } else if (epoch != epoch_) {
    Reject("wrong_epoch",
           "end of epoch " + std::to_string(epoch) + " while the stream is in epoch " +
               std::to_string(epoch_),
           now_ns, &deltas);
  } else if (state_ == StreamState::kActive) {
    EndEpoch("end of stream", StreamState::kEnded, now_ns, &deltas, &last_sequence);
    RetireSession();  // an ended epoch takes no frames: its window goes, and its memory_budget share
  } else if (state_ == StreamState::kIdle) {
    // Already flushed (and StreamEnded published) by the idle timeout.
    sequencer_.CloseAt(last_sequence);
    state_ = StreamState::kEnded;
    spdlog::info("stream '{}': end of epoch {} (after idle timeout)", stream_id_, epoch_);
  }
  Apply(&deltas);
}

void StreamProcessor::OnIdleCheck(int64_t now_ns) {
  if (state_ != StreamState::kActive || now_ns - last_activity_ns_ < options_.idle_timeout_ns) return;
  Deltas deltas;
  EndEpoch("idle timeout", StreamState::kIdle, now_ns, &deltas);
  RetireSession();
  Apply(&deltas);
}

uint64_t StreamProcessor::OnReset(int64_t now_ns) {
  Deltas deltas;
  const uint64_t before = frames_published_epoch_;
  if (state_ == StreamState::kActive) {
    released_.clear();
    sequencer_.Flush(&released_);
    Feed(&released_, now_ns, &deltas);
    FlushSession(now_ns, &deltas);
    StartSession(now_ns, &deltas);
    spdlog::info("stream '{}': reset by control request ({} frames flushed)", stream_id_,
                 frames_published_epoch_ - before);
  }
  Apply(&deltas);
  return frames_published_epoch_ - before;
}

void StreamProcessor::OnShutdown(int64_t now_ns) {
  if (state_ != StreamState::kActive) return;
  Deltas deltas;
  EndEpoch("shutdown", StreamState::kEnded, now_ns, &deltas);
  Apply(&deltas);
}

void StreamProcessor::OnSolveDone(const std::shared_ptr<SolveTicket>& ticket) {
  if (!ticket || ticket->taken) return;
  Deltas deltas;
  Adopt(*ticket, SteadyNowNs(), &deltas);
  Apply(&deltas);
  // The next solve is taken after the next push, exactly as FillByStreaming
  // does, so a daemon whose solves come back in time computes the same output.
}

void StreamProcessor::Adopt(SolveTicket& ticket, int64_t now_ns, Deltas* deltas) {
  if (ticket.taken) return;
  ticket.taken = true;
  if (solve_in_flight_.get() == &ticket) solve_in_flight_.reset();
  if (ticket.failed || !ticket.job || !session_ || ticket.generation != generation_) return;
  try {
    session_->AdoptWindowSolve(std::move(ticket.job));
  } catch (const std::exception& e) {
    SessionFailed(std::string("AdoptWindowSolve threw: ") + e.what(), now_ns, deltas);
  }
}

void StreamProcessor::EndEpoch(const std::string& reason, StreamState next, int64_t now_ns,
                               Deltas* deltas, const uint64_t* last_sequence) {
  released_.clear();
  sequencer_.Flush(&released_);
  Feed(&released_, now_ns, deltas);
  if (last_sequence) sequencer_.CloseAt(*last_sequence);
  FlushSession(now_ns, deltas);
  state_ = next;
  Apply(deltas);
  *deltas = Deltas();
  OutboundMessage m;
  m.kind = OutboundMessage::Kind::kEnded;
  m.stream_id = stream_id_;
  m.epoch = epoch_;
  m.metrics = metrics_;
  m.frames_published = frames_published_epoch_;
  m.reason = reason;
  if (!sink_->Publish(std::move(m))) metrics_->AddReject("publish_overflow");
  const streaming::SessionCounters* c = session_ ? &session_->counters() : nullptr;
  spdlog::info("stream '{}': epoch {} ended ({}), {} frames published, {} window solves adopted ({} late)",
               stream_id_, epoch_, reason, frames_published_epoch_, c ? c->solves_adopted : 0,
               c ? c->solves_late : 0);
}

void StreamProcessor::Feed(std::vector<IngestedFrame>* released, int64_t now_ns, Deltas* deltas) {
  for (IngestedFrame& f : *released) FeedOne(std::move(f), now_ns, deltas);
  released->clear();
}

void StreamProcessor::FeedOne(IngestedFrame frame, int64_t now_ns, Deltas* deltas) {
  if (have_last_capture_ && frame.frame.capture_time_ns < last_capture_time_ns_) {
    Reject("time_backwards",
           "frame " + std::to_string(frame.frame.sequence) + " capture time goes back " +
               std::to_string(last_capture_time_ns_ - frame.frame.capture_time_ns) + " ns",
           now_ns, deltas);
  }
  have_last_capture_ = true;
  last_capture_time_ns_ = frame.frame.capture_time_ns;
  in_session_.push_back(std::move(frame));
  if (!session_) {
    SessionFailed("no session", now_ns, deltas);
    return;
  }
  if (options_.wait_for_late_solves && solve_in_flight_ &&
      session_pushed_ >= solve_in_flight_->adopt_at) {
    // Due now and not back yet: this stream waits (wait_for_late_solves).
    auto ticket = solve_in_flight_;
    ticket->WaitDone();
    Adopt(*ticket, now_ns, deltas);
  }
  ready_.clear();
  const int64_t t0 = SteadyNowNs();
  Status status;
  ++session_pushed_;
  try {
    status = session_->Push(in_session_.back().frame, &ready_);
  } catch (const std::exception& e) {
    SessionFailed(std::string("Push threw: ") + e.what(), now_ns, deltas);
    return;
  } catch (...) {
    SessionFailed("Push threw", now_ns, deltas);
    return;
  }
  const int64_t fill_ns = SteadyNowNs() - t0;
  if (!status.ok()) {
    SessionFailed("Push refused frame " + std::to_string(in_session_.back().frame.sequence) + ": " +
                      status.ToString(),
                  now_ns, deltas);
    return;
  }
  Emit(&ready_, fill_ns, in_session_.back().receive_time_ns, now_ns, deltas);
  TakeSolve();
}

void StreamProcessor::FlushSession(int64_t now_ns, Deltas* deltas) {
  if (!session_) {
    if (!in_session_.empty()) SessionFailed("no session", now_ns, deltas);
    return;
  }
  // One frame at a time, each published as it comes and timed on its own: the
  // first held frame goes out after one frame's work, not the lookahead's, and
  // each frame's fill_ns is its own (a whole flush's time on every frame it
  // released was 3.7% of a 810-frame stream at lookahead 30: mend bench's p99).
  // Bounded: a session that says it holds more than it was given is broken.
  bool more = true;
  const size_t held = in_session_.size();
  for (size_t calls = 0; more && calls <= held; ++calls) {
    ready_.clear();
    const int64_t t0 = SteadyNowNs();
    try {
      more = session_->FlushOne(&ready_);
    } catch (const std::exception& e) {
      SessionFailed(std::string("Flush threw: ") + e.what(), now_ns, deltas);
      return;
    } catch (...) {
      SessionFailed("Flush threw", now_ns, deltas);
      return;
    }
    Emit(&ready_, SteadyNowNs() - t0, 0, now_ns, deltas);
  }
  if (!in_session_.empty()) SessionFailed("Flush kept frames back", now_ns, deltas);
}

void StreamProcessor::Emit(std::vector<streaming::RepairedFrame>* ready, int64_t fill_ns,
                           int64_t release_receive_ns, int64_t now_ns, Deltas* deltas) {
  const int markers = info_->marker_count();
  bool broken = false;
  for (streaming::RepairedFrame& r : *ready) {
    const uint64_t seq = r.input.sequence;
    if (in_session_.empty() || seq < in_session_.front().frame.sequence) {
      broken = true;  // a frame it never got, or released twice: drop it
      continue;
    }
    while (!in_session_.empty() && in_session_.front().frame.sequence < seq) {
      broken = true;  // skipped frames: publish them unrepaired
      PublishRaw(in_session_.front(), deltas);
      in_session_.pop_front();
    }
    if (in_session_.empty() || in_session_.front().frame.sequence != seq) {
      broken = true;
      continue;
    }
    if (r.position_mm.size() != 3 * static_cast<Eigen::Index>(markers) ||
        static_cast<int>(r.state.size()) != markers) {
      broken = true;
      PublishRaw(in_session_.front(), deltas);
    } else {
      PublishFrame(std::move(r), in_session_.front(), fill_ns, release_receive_ns, deltas);
    }
    in_session_.pop_front();
  }
  ready->clear();
  if (broken) SessionFailed("the session broke its ordering or shape contract", now_ns, deltas);
}

void StreamProcessor::PublishFrame(streaming::RepairedFrame frame, const IngestedFrame& source,
                                   int64_t fill_ns, int64_t release_receive_ns, Deltas* deltas) {
  for (streaming::MarkerState s : frame.state) {
    switch (s) {
      case streaming::MarkerState::kFilled: ++deltas->filled; break;
      case streaming::MarkerState::kPredicted: ++deltas->predicted; break;
      case streaming::MarkerState::kUnrecoverable: ++deltas->unrecoverable; break;
      case streaming::MarkerState::kObserved: break;
    }
  }
  if (frame.deadline_missed) ++deltas->deadline_missed;
  OutboundMessage m;
  m.kind = OutboundMessage::Kind::kFrame;
  m.stream_id = stream_id_;
  m.epoch = epoch_;
  m.metrics = metrics_;
  m.frame = std::move(frame);
  m.send_time_ns = source.send_time_ns;
  m.receive_time_ns = source.receive_time_ns;
  m.decode_ns = source.decode_ns;
  m.fill_ns = fill_ns;
  m.release_receive_time_ns = release_receive_ns;
  m.held_frames = static_cast<uint32_t>(sequencer_.held() + (session_ ? session_->pending_frames() : 0));
  ++frames_published_epoch_;
  if (!sink_->Publish(std::move(m))) deltas->AddReject("publish_overflow");
}

void StreamProcessor::PublishRaw(const IngestedFrame& source, Deltas* deltas) {
  streaming::RepairedFrame r;
  r.input = source.frame;
  const int markers = source.frame.marker_count();
  r.position_mm = source.frame.position_mm;
  r.state.assign(markers, streaming::MarkerState::kObserved);
  r.error_mm = Eigen::VectorXf::Zero(markers);
  for (int m = 0; m < markers; ++m) {
    if (!source.frame.observed[m]) {
      r.state[m] = streaming::MarkerState::kUnrecoverable;
      r.position_mm.segment<3>(3 * m).setZero();
    }
  }
  r.deadline_missed = true;
  deltas->AddReject("session_error");
  PublishFrame(std::move(r), source, 0, 0, deltas);
}

void StreamProcessor::SessionFailed(const std::string& what, int64_t now_ns, Deltas* deltas) {
  uint64_t suppressed = 0;
  if (log_limiter_.Allow("session_error", now_ns, &suppressed)) {
    spdlog::error("stream '{}': session failed ({}); {} frames published unrepaired, session restarted{}",
                  stream_id_, what, in_session_.size(),
                  suppressed ? fmt::format(" ({} more failures since the last report)", suppressed)
                             : std::string());
  }
  while (!in_session_.empty()) {
    PublishRaw(in_session_.front(), deltas);
    in_session_.pop_front();
  }
  if (info_ && state_ == StreamState::kActive) StartSession(now_ns, deltas);
}

void StreamProcessor::Reject(const std::string& cause, const std::string& detail, int64_t now_ns,
                             Deltas* deltas) {
  deltas->AddReject(cause);
  uint64_t suppressed = 0;
  if (log_limiter_.Allow(cause, now_ns, &suppressed)) {
    if (suppressed) {
      spdlog::warn("stream '{}': rejected ({}): {} ({} more since the last report)", stream_id_, cause,
                   detail, suppressed);
    } else {
      spdlog::warn("stream '{}': rejected ({}): {}", stream_id_, cause, detail);
    }
  }
}

void StreamProcessor::TakeSolve() {
  if (!session_) return;
  std::unique_ptr<streaming::WindowSolveJob> job;
  try {
    job = session_->TakeWindowSolve();
  } catch (...) {
    return;  // no solve this time; the per-frame path is unaffected
  }
  if (!job) return;
  auto ticket = std::make_shared<SolveTicket>();
  ticket->adopt_at = job->adopt_at_frame();
  ticket->job = std::move(job);
  ticket->generation = generation_;
  solve_in_flight_ = ticket;
  sink_->SubmitSolve(std::move(ticket));
}

void StreamProcessor::Apply(Deltas* d) {
  const streaming::SessionCounters* c = session_ ? &session_->counters() : nullptr;
  metrics_->Update([&](StreamStatsSnapshot& s) {
    s.frames_in += d->frames_in;
    s.markers_filled += d->filled;
    s.markers_predicted += d->predicted;
    s.markers_unrecoverable += d->unrecoverable;
    s.deadline_missed += d->deadline_missed;
    for (const auto& [cause, n] : d->rejects) s.rejects[cause] += n;
    if (d->epoch_started) ++s.epochs;
    if (info_) {
      s.epoch = epoch_;
      s.markers = info_->marker_count();
      s.rate_hz = info_->rate_hz;
      s.lookahead_frames = session_options_.lookahead_frames;
    }
    s.state = state_;
    s.sequence_gaps = sequencer_.gap_frames();
    s.sequence_gap_count = sequencer_.gaps();
    s.model_rank = c ? c->current_rank : 0;
    s.solves = solves_before_ + (c ? c->solves_adopted : 0);
    s.solves_late = solves_late_before_ + (c ? c->solves_late : 0);
    s.prepared_fits = prepared_before_ + (c ? c->prepared_fits : 0);
    s.prepared_fits_taken = prepared_taken_before_ + (c ? c->prepared_fits_taken : 0);
    s.prepared_return_fits = prepared_return_before_ + (c ? c->prepared_return_fits : 0);
    s.prepared_return_fits_taken = prepared_return_taken_before_ + (c ? c->prepared_return_fits_taken : 0);
    s.warms = warms_before_ + (c ? c->warms : 0);
    s.memory_bytes = session_bytes_;
    s.queue_memory_bytes = queue_bytes_;
    decoder_invalid_ += d->invalid_values;
    s.invalid_values = decoder_invalid_ + invalid_before_ + (c ? c->invalid_values : 0);
  });
}

}  // namespace mend::server
