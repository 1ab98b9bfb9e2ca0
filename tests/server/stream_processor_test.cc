#include "server/stream_processor.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include "streaming/session_timing.h"

namespace mend::server {
namespace {

using streaming::Frame;
using streaming::MarkerState;
using streaming::RepairedFrame;
using streaming::StreamInfo;

// Collects what a processor publishes; runs solves at once.
class RecordingSink : public StreamSink {
 public:
  bool Publish(OutboundMessage m) override {
    if (full) return false;
    if (m.kind == OutboundMessage::Kind::kEnded && m.metrics) at_end.push_back(m.metrics->Snapshot());
    messages.push_back(std::move(m));
    return true;
  }
  void SubmitSolve(std::shared_ptr<SolveTicket> ticket) override {
    if (defer_solves) {
      deferred.push_back(std::move(ticket));
      return;
    }
    ticket->job->Run();
    ticket->MarkDone();
    solves.push_back(std::move(ticket));
  }
  void SetQueueShareBytes(uint64_t bytes) override { queue_shares.push_back(bytes); }
  bool MoreQueued() const override {
    ++more_queued_asked;
    return false;
  }
  void WarmDueAt(int64_t steady_ns) override { warm_due.push_back(steady_ns); }
  mutable int more_queued_asked = 0;  // MoreQueued calls (the processor asks before Prepare)
  std::vector<int64_t> warm_due;      // every WarmDueAt, in order
  std::vector<uint64_t> queue_shares;                 // every SetQueueShareBytes, in order
  bool defer_solves = false;                          // run later, by hand
  std::vector<std::shared_ptr<SolveTicket>> deferred;
  std::vector<uint64_t> FrameSequences() const {
    std::vector<uint64_t> out;
    for (const auto& m : messages)
      if (m.kind == OutboundMessage::Kind::kFrame) out.push_back(m.frame.input.sequence);
    return out;
  }
  const OutboundMessage* Last(OutboundMessage::Kind kind) const {
    for (auto it = messages.rbegin(); it != messages.rend(); ++it)
      if (it->kind == kind) return &*it;
    return nullptr;
  }
  bool full = false;
  std::vector<OutboundMessage> messages;
  std::vector<StreamStatsSnapshot> at_end;  // the stream's status as each StreamEnded went out
  std::vector<std::shared_ptr<SolveTicket>> solves;
};

constexpr int kMarkers = 6;
constexpr double kRate = 100.0;

IngestedDescription Description(uint64_t epoch, int markers = kMarkers) {
  IngestedDescription d;
  d.epoch = epoch;
  d.info.stream_id = "s";
  d.info.rate_hz = kRate;
  for (int m = 0; m < markers; ++m) d.info.labels.push_back("M" + std::to_string(m));
  return d;
}

// A rigid body of kMarkers markers turning slowly; marker 2 missing in
// frames 40..59.
IngestedFrame MakeFrame(uint64_t sequence, uint64_t epoch = 1, int markers = kMarkers) {
  IngestedFrame f;
  f.epoch = epoch;
  f.frame.sequence = sequence;
  f.frame.capture_time_ns = static_cast<int64_t>(sequence) * 10'000'000;
  f.frame.position_mm.resize(3 * markers);
  f.frame.observed.assign(markers, 1);
  const double a = 0.01 * double(sequence);
  for (int m = 0; m < markers; ++m) {
    const double r = 100.0 + 20.0 * m, z = 30.0 * (m % 3);
    f.frame.position_mm.segment<3>(3 * m) << r * std::cos(a + m), r * std::sin(a + m), z + m;
  }
  if (sequence >= 40 && sequence < 60 && markers > 2) {
    f.frame.observed[2] = 0;
    f.frame.position_mm.segment<3>(6).setZero();
  }
  f.receive_time_ns = 1000 + static_cast<int64_t>(sequence);
  return f;
}

StreamProcessorOptions Options(double lookahead_ms = 0, int reorder = 4) {
  StreamProcessorOptions o;
  o.reorder_frames = reorder;
  o.idle_timeout_ns = 1'000'000'000;
  o.log_interval_ns = 1'000'000'000;
  o.session_options = [lookahead_ms](double rate) {
    streaming::SessionTiming t;
    t.lookahead_ms = lookahead_ms;
    t.window_ms = 2000;
    return streaming::SessionOptionsFromTiming(rate, t);
  };
  return o;
}

struct Fixture {
  explicit Fixture(StreamProcessorOptions options = Options(),
                   SessionFactory factory = DefaultSessionFactory())
      : metrics(std::make_shared<StreamMetrics>("s")),
        processor("s", std::move(options), std::move(factory), &sink, metrics) {}
  uint64_t Reject(const std::string& cause) const { return RejectsOf(metrics->Snapshot(), cause); }
  RecordingSink sink;
  std::shared_ptr<StreamMetrics> metrics;
  StreamProcessor processor;
};

// Pushes frames 0, 1, ... of an active stream until its processor hands out
// a window solve (the sink defers them); *next is the frame after the last
// pushed. The ticket, taken from the sink; null (and a test failure) if none.
std::shared_ptr<SolveTicket> PushUntilASolveIsTaken(Fixture& fx, uint64_t* next) {
  uint64_t q = 0;
  for (; q < 400 && fx.sink.deferred.empty(); ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  *next = q;
  EXPECT_EQ(fx.sink.deferred.size(), 1u) << "no window solve was taken";
  if (fx.sink.deferred.size() != 1) return nullptr;
  auto ticket = std::move(fx.sink.deferred.front());
  fx.sink.deferred.clear();
  return ticket;
}

// Starts stream 1 with its solves deferred and pushes frames until it hands
// out a window solve (PushUntilASolveIsTaken).
std::shared_ptr<SolveTicket> StartAndTakeASolve(Fixture& fx, uint64_t* next) {
  fx.sink.defer_solves = true;
  fx.processor.OnDescription(Description(1), 0);
  return PushUntilASolveIsTaken(fx, next);
}

TEST(StreamProcessor, PublishesEveryFrameOnceInOrderWithObservedValuesUnchanged) {
  for (double lookahead_ms : {0.0, 50.0}) {
    Fixture fx(Options(lookahead_ms));
    fx.processor.OnDescription(Description(1), 0);
    std::vector<IngestedFrame> sent;
    for (uint64_t q = 0; q < 200; ++q) {
      sent.push_back(MakeFrame(q));
      fx.processor.OnFrame(MakeFrame(q), 0);
    }
    fx.processor.OnEnd(1, 199, 0);
    std::vector<uint64_t> expect(200);
    for (uint64_t q = 0; q < 200; ++q) expect[q] = q;
    ASSERT_EQ(fx.sink.FrameSequences(), expect) << lookahead_ms;
    size_t i = 0;
    for (const auto& m : fx.sink.messages) {
      if (m.kind != OutboundMessage::Kind::kFrame) continue;
      const Frame& in = sent[i++].frame;
      for (int k = 0; k < kMarkers; ++k) {
        if (!in.observed[k]) {
          EXPECT_NE(m.frame.state[k], MarkerState::kObserved);
          continue;
        }
        EXPECT_EQ(m.frame.state[k], MarkerState::kObserved);
        for (int c = 0; c < 3; ++c)
          ASSERT_EQ(m.frame.position_mm[3 * k + c], in.position_mm[3 * k + c]);
      }
    }
    const auto* ended = fx.sink.Last(OutboundMessage::Kind::kEnded);
    ASSERT_NE(ended, nullptr);
    EXPECT_EQ(ended->reason, "end of stream");
    EXPECT_EQ(ended->frames_published, 200u);
    const auto stats = fx.metrics->Snapshot();
    EXPECT_EQ(stats.frames_in, 200u);
    EXPECT_EQ(stats.markers_filled + stats.markers_predicted + stats.markers_unrecoverable, 20u);
    EXPECT_EQ(stats.state, StreamState::kEnded);
    EXPECT_EQ(stats.lookahead_frames, lookahead_ms == 0 ? 0 : 5);
  }
}

TEST(StreamProcessor, LookaheadHoldsFramesUntilTheirFutureArrives) {
  Fixture fx(Options(30.0));  // 3 frames at 100 Hz
  fx.processor.OnDescription(Description(1), 0);
  for (uint64_t q = 0; q < 3; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  EXPECT_TRUE(fx.sink.FrameSequences().empty());
  fx.processor.OnFrame(MakeFrame(3), 0);
  EXPECT_EQ(fx.sink.FrameSequences(), (std::vector<uint64_t>{0}));
  EXPECT_EQ(fx.sink.Last(OutboundMessage::Kind::kFrame)->held_frames, 3u);
  // Released by frame 3's arrival, not its own.
  EXPECT_EQ(fx.sink.Last(OutboundMessage::Kind::kFrame)->release_receive_time_ns,
            MakeFrame(3).receive_time_ns);
  EXPECT_NE(MakeFrame(3).receive_time_ns, MakeFrame(0).receive_time_ns);
}

TEST(StreamProcessor, RejectsAndCountsBadFramesWithoutAffectingGoodOnes) {
  Fixture fx;
  fx.processor.OnFrame(MakeFrame(0), 0);  // before the description
  EXPECT_EQ(fx.Reject("unknown_stream"), 1u);
  fx.processor.OnDescription(Description(1), 0);
  fx.processor.OnFrame(MakeFrame(0), 0);
  fx.processor.OnFrame(MakeFrame(1, /*epoch=*/7), 0);
  fx.processor.OnFrame(MakeFrame(1, 1, kMarkers + 1), 0);
  fx.processor.OnFrame(MakeFrame(0), 0);  // duplicate
  fx.processor.OnFrame(MakeFrame(1), 0);
  IngestedFrame bad_residuals = MakeFrame(2);
  bad_residuals.frame.residual_mm = Eigen::VectorXd::Zero(2);
  fx.processor.OnFrame(bad_residuals, 0);
  fx.processor.OnFrame(MakeFrame(2), 0);
  EXPECT_EQ(fx.Reject("wrong_epoch"), 1u);
  EXPECT_EQ(fx.Reject("marker_count"), 2u);
  EXPECT_EQ(fx.Reject("duplicate"), 1u);
  EXPECT_EQ(fx.sink.FrameSequences(), (std::vector<uint64_t>{0, 1, 2}));
  EXPECT_EQ(fx.metrics->Snapshot().frames_in, 3u);
}

TEST(StreamProcessor, ReordersAndCountsGapsAndLateFrames) {
  Fixture fx(Options(0, /*reorder=*/2));
  fx.processor.OnDescription(Description(1), 0);
  for (uint64_t q : {0, 2, 1, 3, 6, 7, 8, 4}) fx.processor.OnFrame(MakeFrame(q), 0);
  // 4 and 5 were given up when 8 arrived (third held frame); 4 is then too late.
  EXPECT_EQ(fx.sink.FrameSequences(), (std::vector<uint64_t>{0, 1, 2, 3, 6, 7, 8}));
  const auto s = fx.metrics->Snapshot();
  EXPECT_EQ(s.sequence_gaps, 2u);
  EXPECT_EQ(RejectsOf(s, "too_late"), 1u);
  EXPECT_EQ(s.frames_in, 7u);
}

TEST(StreamProcessor, NewEpochFlushesHeldFramesThenEndsAndRestarts) {
  Fixture fx(Options(50.0));
  fx.processor.OnDescription(Description(1), 0);
  for (uint64_t q = 0; q < 20; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  EXPECT_EQ(fx.sink.FrameSequences().size(), 15u);
  fx.processor.OnDescription(Description(2), 0);
  EXPECT_EQ(fx.sink.FrameSequences().size(), 20u);
  const auto* ended = fx.sink.Last(OutboundMessage::Kind::kEnded);
  ASSERT_NE(ended, nullptr);
  EXPECT_EQ(ended->reason, "new epoch");
  EXPECT_EQ(ended->epoch, 1u);
  EXPECT_EQ(ended->frames_published, 20u);
  EXPECT_EQ(fx.sink.messages.back().kind, OutboundMessage::Kind::kDescription);
  EXPECT_EQ(fx.sink.messages.back().epoch, 2u);
  // The new epoch restarts sequence numbers; old-epoch stragglers are refused.
  fx.processor.OnFrame(MakeFrame(0, 2), 0);
  fx.processor.OnFrame(MakeFrame(20, 1), 0);
  EXPECT_EQ(fx.Reject("wrong_epoch"), 1u);
  EXPECT_EQ(fx.Reject("duplicate"), 0u);
  EXPECT_EQ(fx.metrics->Snapshot().epochs, 2u);
}

TEST(StreamProcessor, DescriptionChangingMarkersMidEpochIsRejected) {
  Fixture fx;
  fx.processor.OnDescription(Description(1), 0);
  fx.processor.OnFrame(MakeFrame(0), 0);
  fx.processor.OnDescription(Description(1, kMarkers + 2), 0);
  EXPECT_EQ(fx.Reject("description_changed"), 1u);
  fx.processor.OnFrame(MakeFrame(1), 0);
  EXPECT_EQ(fx.sink.FrameSequences(), (std::vector<uint64_t>{0, 1}));
}

TEST(StreamProcessor, RepeatedDescriptionIsRepublishedAtMostOncePerSecond) {
  Fixture fx;
  fx.processor.OnDescription(Description(1), 0);
  fx.processor.OnDescription(Description(1), 500'000'000);
  fx.processor.OnDescription(Description(1), 1'200'000'000);
  int descriptions = 0;
  for (const auto& m : fx.sink.messages) descriptions += m.kind == OutboundMessage::Kind::kDescription;
  EXPECT_EQ(descriptions, 2);
  EXPECT_EQ(fx.metrics->Snapshot().epochs, 1u);
}

TEST(StreamProcessor, FramesAfterEndAreRejectedUntilANewDescription) {
  Fixture fx;
  fx.processor.OnDescription(Description(1), 0);
  fx.processor.OnFrame(MakeFrame(0), 0);
  fx.processor.OnEnd(1, 0, 0);
  fx.processor.OnFrame(MakeFrame(1), 0);
  EXPECT_EQ(fx.Reject("after_end"), 1u);
  fx.processor.OnDescription(Description(1), 0);  // same epoch, restarted
  fx.processor.OnFrame(MakeFrame(0), 0);
  EXPECT_EQ(fx.sink.FrameSequences(), (std::vector<uint64_t>{0, 0}));
}

TEST(StreamProcessor, EndCountsFramesThatNeverCame) {
  Fixture fx;
  fx.processor.OnDescription(Description(1), 0);
  fx.processor.OnFrame(MakeFrame(0), 0);
  fx.processor.OnFrame(MakeFrame(1), 0);
  fx.processor.OnEnd(1, 4, 0);
  EXPECT_EQ(fx.metrics->Snapshot().sequence_gaps, 3u);
}

TEST(StreamProcessor, IdleTimeoutFlushesAndALaterFrameResumes) {
  Fixture fx(Options(50.0));
  fx.processor.OnDescription(Description(1), 0);
  for (uint64_t q = 0; q < 10; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  fx.processor.OnIdleCheck(500'000'000);  // not yet
  EXPECT_EQ(fx.sink.FrameSequences().size(), 5u);
  fx.processor.OnIdleCheck(1'000'000'001);
  EXPECT_EQ(fx.sink.FrameSequences().size(), 10u);
  EXPECT_EQ(fx.sink.Last(OutboundMessage::Kind::kEnded)->reason, "idle timeout");
  EXPECT_EQ(fx.metrics->Snapshot().state, StreamState::kIdle);
  fx.processor.OnFrame(MakeFrame(10), 2'000'000'000);
  EXPECT_EQ(fx.metrics->Snapshot().state, StreamState::kActive);
  EXPECT_EQ(fx.sink.messages.back().kind, OutboundMessage::Kind::kDescription);
  fx.processor.OnEnd(1, 10, 2'000'000'000);
  EXPECT_EQ(fx.sink.FrameSequences().size(), 11u);
}

TEST(StreamProcessor, ShutdownFlushesHeldFrames) {
  Fixture fx(Options(50.0));
  fx.processor.OnDescription(Description(1), 0);
  for (uint64_t q = 0; q < 10; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  fx.processor.OnShutdown(0);
  EXPECT_EQ(fx.sink.FrameSequences().size(), 10u);
  EXPECT_EQ(fx.sink.Last(OutboundMessage::Kind::kEnded)->reason, "shutdown");
}

// The engine's session, except that each FlushOne notes how many frames the
// sink had been handed when it was called.
class FlushWatchingSession : public streaming::Session {
 public:
  FlushWatchingSession(std::unique_ptr<streaming::Session> inner, const RecordingSink* sink,
                       std::vector<size_t>* published_at_flush)
      : inner_(std::move(inner)), sink_(sink), published_at_flush_(published_at_flush) {}
  Status Push(const Frame& frame, std::vector<RepairedFrame>* ready) override {
    return inner_->Push(frame, ready);
  }
  void Flush(std::vector<RepairedFrame>* ready) override { inner_->Flush(ready); }
  bool FlushOne(std::vector<RepairedFrame>* ready) override {
    published_at_flush_->push_back(sink_->FrameSequences().size());
    return inner_->FlushOne(ready);
  }
  void Reset() override { inner_->Reset(); }
  std::unique_ptr<streaming::WindowSolveJob> TakeWindowSolve() override { return inner_->TakeWindowSolve(); }
  void AdoptWindowSolve(std::unique_ptr<streaming::WindowSolveJob> job) override {
    inner_->AdoptWindowSolve(std::move(job));
  }
  const streaming::SessionCounters& counters() const override { return inner_->counters(); }
  const StreamInfo& info() const override { return inner_->info(); }
  const streaming::SessionOptions& options() const override { return inner_->options(); }
  int pending_frames() const override { return inner_->pending_frames(); }

 private:
  std::unique_ptr<streaming::Session> inner_;
  const RecordingSink* sink_;
  std::vector<size_t>* published_at_flush_;
};

// At the end of a stream the held frames go out one at a time, each handed to
// the publisher before the next is filled (so the first waits one frame's
// work, not the lookahead's, and each frame's fill time is its own), in order,
// each saying how many frames were still held behind it.
TEST(StreamProcessor, AnEndPublishesEachHeldFrameBeforeFillingTheNext) {
  std::vector<size_t> published_at_flush;
  const RecordingSink* sink = nullptr;
  SessionFactory factory = [&](const StreamInfo& info, const streaming::SessionOptions& options)
      -> Result<std::unique_ptr<streaming::Session>> {
    auto inner = DefaultSessionFactory()(info, options);
    if (!inner.ok()) return inner.status();
    return std::unique_ptr<streaming::Session>(
        new FlushWatchingSession(std::move(*inner), sink, &published_at_flush));
  };
  Fixture fx(Options(100.0), factory);  // 10 frames at 100 Hz
  sink = &fx.sink;
  fx.processor.OnDescription(Description(1), 0);
  for (uint64_t q = 0; q < 50; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  ASSERT_EQ(fx.sink.FrameSequences().size(), 40u);
  fx.processor.OnEnd(1, 49, 0);
  std::vector<uint64_t> expect(50);
  for (uint64_t q = 0; q < 50; ++q) expect[q] = q;
  EXPECT_EQ(fx.sink.FrameSequences(), expect);
  // 10 calls, each releasing one frame (the tenth says nothing more is held):
  // the first with 40 frames out, each later one after the frame before went out.
  std::vector<size_t> want;
  for (size_t k = 40; k < 50; ++k) want.push_back(k);
  EXPECT_EQ(published_at_flush, want);
  std::vector<uint32_t> held;
  for (const auto& m : fx.sink.messages)
    if (m.kind == OutboundMessage::Kind::kFrame && m.frame.input.sequence >= 40) held.push_back(m.held_frames);
  EXPECT_EQ(held, (std::vector<uint32_t>{9, 8, 7, 6, 5, 4, 3, 2, 1, 0}));
  // Those the end released say so; the others name the frame that did.
  for (const auto& m : fx.sink.messages) {
    if (m.kind != OutboundMessage::Kind::kFrame) continue;
    const uint64_t q = m.frame.input.sequence;
    EXPECT_EQ(m.release_receive_time_ns, q >= 40 ? 0 : MakeFrame(q + 10).receive_time_ns) << q;
  }
}

// A client that has seen StreamEnded may act on the status at once (the
// daemon forgets ended streams to make room for new ones), so the status must
// already show the end, with every frame of the epoch counted once.
TEST(StreamProcessor, StatusShowsTheEndBeforeStreamEndedIsPublished) {
  Fixture fx(Options(50.0));
  fx.processor.OnDescription(Description(1), 0);
  for (uint64_t q = 0; q < 10; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  fx.processor.OnIdleCheck(1'000'000'001);
  fx.processor.OnFrame(MakeFrame(10), 2'000'000'000);
  fx.processor.OnEnd(1, 10, 2'000'000'000);
  fx.processor.OnDescription(Description(2), 2'000'000'000);
  for (uint64_t q = 0; q < 5; ++q) fx.processor.OnFrame(MakeFrame(q, 2), 2'000'000'000);
  fx.processor.OnDescription(Description(3), 2'000'000'000);  // a new epoch follows at once
  fx.processor.OnShutdown(2'000'000'000);
  ASSERT_EQ(fx.sink.at_end.size(), 4u);
  EXPECT_EQ(fx.sink.at_end[0].state, StreamState::kIdle);
  EXPECT_EQ(fx.sink.at_end[0].frames_in, 10u);
  EXPECT_EQ(fx.sink.at_end[1].state, StreamState::kEnded);
  EXPECT_EQ(fx.sink.at_end[1].frames_in, 11u);
  // Replaced by a new epoch, the stream stays active: it is never forgotten
  // between its two epochs.
  EXPECT_EQ(fx.sink.at_end[2].state, StreamState::kActive);
  EXPECT_EQ(fx.sink.at_end[2].frames_in, 16u);
  EXPECT_EQ(fx.sink.at_end[3].state, StreamState::kEnded);
  const auto stats = fx.metrics->Snapshot();
  EXPECT_EQ(stats.frames_in, 16u);
  EXPECT_EQ(stats.epochs, 3u);
}

TEST(StreamProcessor, ResetFlushesAndKeepsServing) {
  Fixture fx(Options(50.0));
  fx.processor.OnDescription(Description(1), 0);
  for (uint64_t q = 0; q < 10; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  EXPECT_EQ(fx.processor.OnReset(0), 5u);
  for (uint64_t q = 10; q < 20; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  fx.processor.OnEnd(1, 19, 0);
  std::vector<uint64_t> expect(20);
  for (uint64_t q = 0; q < 20; ++q) expect[q] = q;
  EXPECT_EQ(fx.sink.FrameSequences(), expect);
}

// A budget exactly one stream's share large: the stream takes all of it, keeps it
// through a reset and a replaced session (no other stream could take it in
// between), gives it back at its end, and the next epoch takes it again.
// A second stream finds no room and is refused, counted.
TEST(StreamProcessor, MemoryBudgetIsHeldThroughResetsAndGivenBackAtTheEnd) {
  auto opts = Options(50.0);
  auto session_options = opts.session_options(kRate);
  ASSERT_TRUE(session_options.ok());
  const uint64_t bytes = MemoryShareOf(kMarkers, *session_options, opts).total;
  ASSERT_GT(bytes, streaming::SessionMemoryBytes(kMarkers, *session_options));
  opts.memory_budget = std::make_shared<MemoryBudget>(bytes);
  Fixture fx(opts);
  Fixture other(opts);
  fx.processor.OnDescription(Description(1), 0);
  EXPECT_EQ(opts.memory_budget->reserved(), bytes);
  EXPECT_EQ(fx.metrics->Snapshot().memory_bytes, bytes);
  for (uint64_t q = 0; q < 10; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  fx.processor.OnReset(0);
  EXPECT_EQ(fx.Reject("memory_budget"), 0u);
  EXPECT_EQ(opts.memory_budget->reserved(), bytes);
  other.processor.OnDescription(Description(1), 0);
  EXPECT_EQ(other.Reject("memory_budget"), 1u);
  EXPECT_FALSE(other.processor.has_description());
  EXPECT_EQ(other.metrics->Snapshot().memory_bytes, 0u);
  for (uint64_t q = 10; q < 20; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  fx.processor.OnEnd(1, 19, 0);
  std::vector<uint64_t> expect(20);
  for (uint64_t q = 0; q < 20; ++q) expect[q] = q;
  EXPECT_EQ(fx.sink.FrameSequences(), expect);
  EXPECT_EQ(opts.memory_budget->reserved(), 0u);
  EXPECT_EQ(fx.metrics->Snapshot().memory_bytes, 0u);
  other.processor.OnDescription(Description(1), 0);
  EXPECT_TRUE(other.processor.has_description());
  EXPECT_EQ(opts.memory_budget->reserved(), bytes);
  // A stream with twice the markers needs more than the budget holds at all.
  fx.processor.OnDescription(Description(2, 2 * kMarkers), 0);
  EXPECT_EQ(fx.Reject("memory_budget"), 1u);
  EXPECT_EQ(opts.memory_budget->reserved(), bytes);
}

// A stream's share is its session's and its queue's; the queue's part goes to
// the sink. A window solve still running when its session is dropped keeps
// its part of the share until it finishes, so a stream starting then cannot
// take memory the solve still holds; the part comes back when the solve's
// thread marks it done, before the processor's queue hears of it.
TEST(StreamProcessor, QueueAndARunningSolveOfADroppedSessionAreInTheBudget) {
  auto opts = Options(50.0);
  opts.queue_frames = 1000;
  auto session_options = opts.session_options(kRate);
  ASSERT_TRUE(session_options.ok());
  const uint64_t queue = QueueMemoryBytes(kMarkers, 1000);
  // The session, the frames the processor holds (reorder 4, lookahead 5, 1).
  const uint64_t session = streaming::SessionMemoryBytes(kMarkers, *session_options) + QueueMemoryBytes(kMarkers, 10);
  ASSERT_EQ(session_options->lookahead_frames, 5);
  EXPECT_EQ(MemoryShareOf(kMarkers, *session_options, opts).total, session + queue);
  EXPECT_EQ(MemoryShareOf(kMarkers, *session_options, opts).queue, queue);
  const uint64_t solve = streaming::WindowSolveMemoryBytes(kMarkers, *session_options);
  ASSERT_GT(solve, 0u);
  ASSERT_LT(solve, session);
  opts.memory_budget = std::make_shared<MemoryBudget>(uint64_t{1} << 30);
  Fixture fx(opts);
  fx.sink.defer_solves = true;
  fx.processor.OnDescription(Description(1), 0);
  EXPECT_EQ(opts.memory_budget->reserved(), session + queue);
  EXPECT_EQ(fx.metrics->Snapshot().memory_bytes, session + queue);
  EXPECT_EQ(fx.metrics->Snapshot().queue_memory_bytes, queue);
  EXPECT_EQ(fx.sink.queue_shares, std::vector<uint64_t>{queue});
  uint64_t q = 0;
  auto ticket = PushUntilASolveIsTaken(fx, &q);
  ASSERT_TRUE(ticket);
  fx.processor.OnEnd(1, q - 1, 0);
  EXPECT_EQ(fx.metrics->Snapshot().memory_bytes, 0u);
  EXPECT_EQ(fx.sink.queue_shares.back(), 0u);
  EXPECT_EQ(opts.memory_budget->reserved(), solve);  // the solve still runs
  EXPECT_EQ(opts.memory_budget->lingering(), solve);
  ticket->job->Run();
  ticket->MarkDone();
  EXPECT_EQ(opts.memory_budget->reserved(), 0u);
  EXPECT_EQ(opts.memory_budget->lingering(), 0u);
  EXPECT_EQ(ticket->job, nullptr);  // freed with its part
  fx.processor.OnSolveDone(ticket);  // discarded: its session is gone
  EXPECT_EQ(opts.memory_budget->reserved(), 0u);
  ticket.reset();
  EXPECT_EQ(opts.memory_budget->reserved(), 0u);
}

// A solve that finished before its session is dropped (its completion still
// on the way to the queue) keeps nothing: its job goes at once and its part
// comes back with the session's share.
TEST(StreamProcessor, ASolveDoneBeforeItsSessionIsDroppedKeepsNothing) {
  auto opts = Options(50.0);
  opts.queue_frames = 100;
  opts.memory_budget = std::make_shared<MemoryBudget>(uint64_t{1} << 30);
  Fixture fx(opts);
  uint64_t q = 0;
  auto ticket = StartAndTakeASolve(fx, &q);
  ASSERT_TRUE(ticket);
  ticket->job->Run();
  ticket->MarkDone();
  fx.processor.OnEnd(1, q - 1, 0);
  EXPECT_EQ(opts.memory_budget->reserved(), 0u);
  EXPECT_EQ(opts.memory_budget->lingering(), 0u);
  EXPECT_EQ(ticket->job, nullptr);
  EXPECT_EQ(ticket->memory.bytes(), 0u);
  fx.processor.OnSolveDone(ticket);
  EXPECT_EQ(fx.sink.FrameSequences().size(), size_t(q));
}

// A budget one stream's share and half a solve's part: stream A ends while
// its window solve runs, and stream B, as large, arrives at once. B fits only once A's
// solve gives its part back, so B waits for it (A's solve finishing on
// another thread, 50 ms later) instead of being refused; B's first frames are
// then filled as any stream's. With a wait too short for the solve, B is
// refused `memory_budget` as before, and the budget is left as it was.
TEST(StreamProcessor, AStreamThatFitsOnceAnEndedStreamsSolveFinishesWaitsForIt) {
  for (const bool long_enough : {true, false}) {
    SCOPED_TRACE(long_enough ? "wait 10 s" : "wait 1 ms");
    auto opts = Options(50.0);
    opts.queue_frames = 100;
    opts.memory_wait_ns = long_enough ? 10'000'000'000 : 1'000'000;
    auto session_options = opts.session_options(kRate);
    ASSERT_TRUE(session_options.ok());
    const uint64_t share = MemoryShareOf(kMarkers, *session_options, opts).total;
    const uint64_t solve = streaming::WindowSolveMemoryBytes(kMarkers, *session_options);
    ASSERT_GT(solve, 0u);
    opts.memory_budget = std::make_shared<MemoryBudget>(share + solve / 2);
    Fixture a(opts), b(opts);
    uint64_t q = 0;
    auto ticket = StartAndTakeASolve(a, &q);
    ASSERT_TRUE(ticket);
    a.processor.OnEnd(1, q - 1, 0);
    const uint64_t kept = opts.memory_budget->reserved();
    ASSERT_EQ(kept, solve);  // what keeps B out
    ASSERT_EQ(opts.memory_budget->lingering(), kept);
    std::mutex mu;
    std::condition_variable cv;
    bool finish = false;
    std::thread solver([&] {
      {
        std::unique_lock lock(mu);
        if (!long_enough) cv.wait(lock, [&] { return finish; });
      }
      if (long_enough) std::this_thread::sleep_for(std::chrono::milliseconds(50));
      ticket->job->Run();
      ticket->MarkDone();
    });
    b.processor.OnDescription(Description(1), 0);
    if (!long_enough) {
      // Refused before the solve finished: the budget holds only A's part.
      EXPECT_EQ(b.Reject("memory_budget"), 1u);
      EXPECT_EQ(opts.memory_budget->reserved(), kept);
      {
        std::lock_guard lock(mu);
        finish = true;
      }
      cv.notify_all();
      solver.join();
      EXPECT_EQ(opts.memory_budget->reserved(), 0u);
      continue;
    }
    solver.join();
    EXPECT_EQ(b.Reject("memory_budget"), 0u);
    EXPECT_EQ(b.processor.state(), StreamState::kActive);
    EXPECT_EQ(opts.memory_budget->reserved(), share);
    EXPECT_EQ(opts.memory_budget->lingering(), 0u);
    for (uint64_t f = 0; f < 20; ++f) b.processor.OnFrame(MakeFrame(f), 0);
    b.processor.OnEnd(1, 19, 0);
    EXPECT_EQ(b.sink.FrameSequences().size(), 20u);
    b.sink.deferred.clear();
    EXPECT_EQ(opts.memory_budget->reserved(), 0u);
  }
}

// A budget exactly one stream's share: a reset while the stream's solve runs
// does not fit beside that solve's part, so it waits for the solve (run here
// on another thread, late) instead of refusing the stream.
TEST(StreamProcessor, AResetThatNeedsItsRunningSolvesMemoryWaitsForIt) {
  auto opts = Options(50.0);
  opts.queue_frames = 100;
  auto session_options = opts.session_options(kRate);
  ASSERT_TRUE(session_options.ok());
  const uint64_t share = MemoryShareOf(kMarkers, *session_options, opts).total;
  opts.memory_budget = std::make_shared<MemoryBudget>(share);
  Fixture fx(opts);
  uint64_t q = 0;
  auto ticket = StartAndTakeASolve(fx, &q);
  ASSERT_TRUE(ticket);
  std::thread solver([ticket] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ticket->job->Run();
    ticket->MarkDone();
  });
  fx.processor.OnReset(0);
  solver.join();
  EXPECT_EQ(fx.Reject("memory_budget"), 0u);
  EXPECT_EQ(fx.processor.state(), StreamState::kActive);
  EXPECT_EQ(ticket->memory.bytes(), 0u);
  EXPECT_EQ(opts.memory_budget->reserved(), share);
  for (; q < 420; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  fx.processor.OnEnd(1, q - 1, 0);
  EXPECT_EQ(fx.sink.FrameSequences().size(), size_t(q));
  // The new session's own solve, if one was taken, keeps its part until it goes.
  uint64_t kept = 0;
  for (const auto& t : fx.sink.deferred) kept += t->memory.bytes();
  EXPECT_EQ(opts.memory_budget->reserved(), kept);
  fx.sink.deferred.clear();
  EXPECT_EQ(opts.memory_budget->reserved(), 0u);
}

TEST(StreamProcessor, CountsCaptureTimeGoingBackwards) {
  Fixture fx;
  fx.processor.OnDescription(Description(1), 0);
  fx.processor.OnFrame(MakeFrame(0), 0);
  IngestedFrame back = MakeFrame(1);
  back.frame.capture_time_ns = -5;
  fx.processor.OnFrame(back, 0);
  EXPECT_EQ(fx.Reject("time_backwards"), 1u);
  EXPECT_EQ(fx.sink.FrameSequences(), (std::vector<uint64_t>{0, 1}));
}

// Markers the decoder made missing (NaN, infinite, absurd) are counted per
// stream, the frames still published, and the notice logged at most once per
// log interval however many frames carry them.
TEST(StreamProcessor, InvalidValuesAreCountedAndLoggedOncePerInterval) {
  std::ostringstream log;
  auto previous = spdlog::default_logger();
  auto capture = std::make_shared<spdlog::logger>(
      "capture", std::make_shared<spdlog::sinks::ostream_sink_mt>(log));
  spdlog::set_default_logger(capture);
  Fixture fx;  // log interval 1 s
  fx.processor.OnDescription(Description(1), 0);
  for (uint64_t q = 0; q < 1000; ++q) {
    IngestedFrame f = MakeFrame(q);
    f.frame.observed[1] = 0;  // what the decoder leaves for a NaN coordinate
    f.frame.position_mm.segment<3>(3).setZero();
    f.invalid_values = 1;
    fx.processor.OnFrame(std::move(f), static_cast<int64_t>(q) * 1'000'000);  // 1 ms apart
  }
  IngestedFrame later = MakeFrame(1000);
  later.invalid_values = 2;
  fx.processor.OnFrame(std::move(later), 1'500'000'000);  // past the interval: logged again
  spdlog::set_default_logger(previous);
  const auto s = fx.metrics->Snapshot();
  EXPECT_EQ(s.invalid_values, 1002u);
  EXPECT_EQ(s.frames_in, 1001u);
  EXPECT_EQ(fx.sink.FrameSequences().size(), 1001u);  // causal: every frame out at once
  const std::string text = log.str();
  size_t lines = 0;
  for (size_t at = text.find("(invalid_values)"); at != std::string::npos;
       at = text.find("(invalid_values)", at + 1))
    ++lines;
  EXPECT_EQ(lines, 2u) << text;
  EXPECT_NE(text.find("999 more frames since the last report"), std::string::npos) << text;
}

TEST(StreamProcessor, FullPublisherQueueIsCounted) {
  Fixture fx;
  fx.processor.OnDescription(Description(1), 0);
  fx.sink.full = true;
  fx.processor.OnFrame(MakeFrame(0), 0);
  EXPECT_EQ(fx.Reject("publish_overflow"), 1u);
}

// A session that throws on its third push, or releases frames out of order.
class BrokenSession : public streaming::Session {
 public:
  enum class Mode { kThrow, kSkip, kRefuse };
  BrokenSession(StreamInfo info, streaming::SessionOptions options, Mode mode)
      : info_(std::move(info)), options_(options), mode_(mode) {}
  Status Push(const Frame& frame, std::vector<RepairedFrame>* ready) override {
    ++pushes_;
    if (pushes_ == 3 && mode_ == Mode::kThrow) throw std::runtime_error("boom");
    if (pushes_ == 3 && mode_ == Mode::kRefuse) return Status::Internal("no");
    held_.push_back(frame);
    if (held_.size() < 2) return Status::Ok();
    // Releases the oldest; kSkip drops one on the floor at push 4.
    if (mode_ == Mode::kSkip && pushes_ == 4) held_.erase(held_.begin());
    ready->push_back(Repair(held_.front()));
    held_.erase(held_.begin());
    return Status::Ok();
  }
  void Flush(std::vector<RepairedFrame>* ready) override {
    for (const Frame& f : held_) ready->push_back(Repair(f));
    held_.clear();
  }
  void Reset() override { held_.clear(); }
  std::unique_ptr<streaming::WindowSolveJob> TakeWindowSolve() override { return nullptr; }
  void AdoptWindowSolve(std::unique_ptr<streaming::WindowSolveJob>) override {}
  const streaming::SessionCounters& counters() const override { return counters_; }
  const StreamInfo& info() const override { return info_; }
  const streaming::SessionOptions& options() const override { return options_; }
  int pending_frames() const override { return static_cast<int>(held_.size()); }

 private:
  static RepairedFrame Repair(const Frame& f) {
    RepairedFrame r;
    r.input = f;
    r.position_mm = f.position_mm;
    r.state.assign(f.observed.size(), MarkerState::kObserved);
    r.error_mm = Eigen::VectorXf::Zero(static_cast<int>(f.observed.size()));
    return r;
  }
  StreamInfo info_;
  streaming::SessionOptions options_;
  Mode mode_;
  int pushes_ = 0;
  std::vector<Frame> held_;
  streaming::SessionCounters counters_;
};

SessionFactory BrokenFactory(BrokenSession::Mode mode, int* created) {
  return [mode, created](const StreamInfo& info, const streaming::SessionOptions& options)
             -> Result<std::unique_ptr<streaming::Session>> {
    ++*created;
    return std::unique_ptr<streaming::Session>(new BrokenSession(info, options, mode));
  };
}

TEST(StreamProcessor, SessionThatThrowsIsIsolatedAndEveryFrameStillPublished) {
  for (auto mode : {BrokenSession::Mode::kThrow, BrokenSession::Mode::kSkip,
                    BrokenSession::Mode::kRefuse}) {
    int created = 0;
    Fixture fx(Options(), BrokenFactory(mode, &created));
    fx.processor.OnDescription(Description(1), 0);
    for (uint64_t q = 0; q < 10; ++q) fx.processor.OnFrame(MakeFrame(q), 0);
    fx.processor.OnEnd(1, 9, 0);
    std::vector<uint64_t> expect(10);
    for (uint64_t q = 0; q < 10; ++q) expect[q] = q;
    EXPECT_EQ(fx.sink.FrameSequences(), expect) << int(mode);
    EXPECT_GE(fx.Reject("session_error"), 1u) << int(mode);
    EXPECT_GE(created, 2) << int(mode);  // restarted
    // Frames published unrepaired are marked.
    bool marked = false;
    for (const auto& m : fx.sink.messages)
      if (m.kind == OutboundMessage::Kind::kFrame && m.frame.deadline_missed) marked = true;
    EXPECT_TRUE(marked);
  }
}

TEST(StreamProcessor, FactoryRefusalIsABadDescription) {
  Fixture fx(Options(), [](const StreamInfo&, const streaming::SessionOptions&)
                            -> Result<std::unique_ptr<streaming::Session>> {
    return Status::InvalidArgument("nope");
  });
  fx.processor.OnDescription(Description(1), 0);
  EXPECT_EQ(fx.Reject("bad_description"), 1u);
  EXPECT_FALSE(fx.processor.has_description());
  fx.processor.OnFrame(MakeFrame(0), 0);
  EXPECT_EQ(fx.Reject("unknown_stream"), 1u);
}

TEST(StreamProcessor, SolveOfAReplacedSessionIsDiscarded) {
  Fixture fx;
  fx.processor.OnDescription(Description(1), 0);
  for (uint64_t q = 0; q < 300 && fx.sink.solves.empty(); ++q) fx.processor.OnFrame(MakeFrame(q), 0);
  ASSERT_FALSE(fx.sink.solves.empty()) << "the session never scheduled a window solve";
  auto ticket = fx.sink.solves.front();
  fx.sink.solves.clear();
  fx.processor.OnDescription(Description(2), 0);  // new session
  fx.processor.OnSolveDone(ticket);               // must be ignored, not crash
  fx.processor.OnFrame(MakeFrame(0, 2), 0);
  EXPECT_EQ(fx.metrics->Snapshot().solves, 0u);
}

// The daemon's way (solves back in time, adopted on arrival) and the strict
// way (wait for a late solve) both give exactly FillByStreaming's output, and
// so they do with the next frame's fits prepared between frames (prepare_fits;
// FillByStreaming does not prepare) and with the next emission run dry before
// each frame (warm_lead_ns; OnWarm when the sink was asked to, as mendd's
// ingest thread does).
TEST(StreamProcessor, SolvesBackInTimeOrAwaitedGiveTheOfflineFill) {
  streaming::Motion motion;
  motion.rate_hz = kRate;
  const int frames = 400;
  motion.Resize(frames, kMarkers);
  for (int m = 0; m < kMarkers; ++m) motion.labels[m] = "M" + std::to_string(m);
  for (int f = 0; f < frames; ++f) {
    const IngestedFrame in = MakeFrame(uint64_t(f));
    motion.position_mm.row(f) = in.frame.position_mm.transpose();
    for (int m = 0; m < kMarkers; ++m) motion.observed(f, m) = in.frame.observed[m] != 0;
  }
  for (int f = 150; f < 260; ++f) motion.observed(f, 4) = false;  // a long gap
  streaming::SessionTiming timing;
  timing.lookahead_ms = 50;
  timing.window_ms = 2000;
  auto options = streaming::SessionOptionsFromTiming(kRate, timing);
  ASSERT_TRUE(options.ok());
  auto offline = streaming::FillByStreaming(motion, *options);
  ASSERT_TRUE(offline.ok());

  for (int run = 0; run < 6; ++run) {
    const bool wait = run % 2 == 1;
    StreamProcessorOptions po = Options(50.0);
    po.wait_for_late_solves = wait;
    po.prepare_fits = run >= 2;  // Session::Prepare between frames changes no output
    po.warm_lead_ns = run >= 4 ? 1'000'000 : 0;  // nor does Session::Warm before a frame
    Fixture fx(po);
    fx.sink.defer_solves = true;
    fx.processor.OnDescription(Description(1), 0);
    std::vector<std::thread> runners;
    for (int f = 0; f < frames; ++f) {
      IngestedFrame in;
      in.epoch = 1;
      in.frame = motion.FrameAt(f);
      const int64_t arrived_ns = int64_t{f} * 10'000'000;  // 100 Hz
      fx.processor.OnFrame(std::move(in), arrived_ns);
      if (po.warm_lead_ns > 0) {
        // A warm is asked for the next frame's due time less the lead.
        ASSERT_FALSE(fx.sink.warm_due.empty());
        ASSERT_EQ(fx.sink.warm_due.back(), arrived_ns + 10'000'000 - po.warm_lead_ns) << f;
        fx.processor.OnWarm(fx.sink.warm_due.back());
      }
      for (auto& t : fx.sink.deferred) {
        if (wait) {
          // Run elsewhere; its completion never reaches the queue, so only
          // waiting for it at the due frame can adopt it.
          runners.emplace_back([t] {
            t->job->Run();
            t->MarkDone();
          });
        } else {
          // Back at once, before the frame it is due at.
          t->job->Run();
          t->MarkDone();
          fx.processor.OnSolveDone(t);
        }
      }
      fx.sink.deferred.clear();
    }
    for (auto& r : runners) r.join();
    fx.processor.OnEnd(1, frames - 1, 0);
    int f = 0;
    for (const auto& m : fx.sink.messages) {
      if (m.kind != OutboundMessage::Kind::kFrame) continue;
      ASSERT_LT(f, frames);
      for (int k = 0; k < 3 * kMarkers; ++k)
        ASSERT_EQ(m.frame.position_mm[k], offline->motion.position_mm(f, k)) << run << " " << f;
      ++f;
    }
    EXPECT_EQ(f, frames);
    if (po.prepare_fits) {
      EXPECT_GE(fx.sink.more_queued_asked, frames - 5);
    }
    EXPECT_GT(fx.metrics->Snapshot().solves, 0u);
    EXPECT_EQ(fx.metrics->Snapshot().solves_late, 0u);
    if (po.warm_lead_ns > 0) {
      EXPECT_GE(fx.metrics->Snapshot().warms, static_cast<uint64_t>(frames - 10));
    } else {
      EXPECT_TRUE(fx.sink.warm_due.empty());
      EXPECT_EQ(fx.metrics->Snapshot().warms, 0u);
    }
  }
}

}  // namespace
}  // namespace mend::server
