// The daemon in process, on real loopback sockets, driven by the client
// library: the wiring (ingest thread, per-stream serial queues, publisher, control) end to end.
#include "server/daemon.h"

#include <gtest/gtest.h>

#include <future>
#include <map>
#include <set>
#include <thread>
#include <utility>

#include "client/control_client.h"
#include "client/producer.h"
#include "client/subscriber.h"
#include "proto/codec.h"

namespace mend::server {
namespace {

using namespace std::chrono_literals;

class DaemonTest : public ::testing::Test {
 protected:
  void SetUp() override {
    config_.ingest_endpoint = "tcp://127.0.0.1:*";
    config_.publish_endpoint = "tcp://127.0.0.1:*";
    config_.control_endpoint = "tcp://127.0.0.1:*";
    config_.log_level = "warn";
    // These tests end their streams themselves (end, reset, stop); a loaded
    // machine's stall must not end one by the idle timeout first.
    config_.idle_timeout_ms = 60000;
  }
  void StartDaemon(SessionFactory factory = DefaultSessionFactory()) {
    daemon_ = std::make_unique<Daemon>(config_, std::move(factory));
    Status started = daemon_->Start();
    ASSERT_TRUE(started.ok()) << started.ToString();
    thread_ = std::thread([this] { (void)daemon_->Run(false); });
  }
  void TearDown() override {
    if (daemon_) daemon_->RequestStop();
    if (thread_.joinable()) thread_.join();
  }

  static streaming::StreamInfo Info(const std::string& id, int markers) {
    streaming::StreamInfo info;
    info.stream_id = id;
    info.rate_hz = 100;
    for (int m = 0; m < markers; ++m) info.labels.push_back("M" + std::to_string(m));
    return info;
  }
  static streaming::Frame MakeFrame(uint64_t q, int markers) {
    streaming::Frame f;
    f.sequence = q;
    f.capture_time_ns = int64_t(q) * 10'000'000;
    f.position_mm.resize(3 * markers);
    f.observed.assign(markers, 1);
    for (int i = 0; i < 3 * markers; ++i) f.position_mm[i] = float(100.0 * i + 0.25 * double(q));
    if (q % 7 == 3) {
      f.observed[1] = 0;
      f.position_mm.segment<3>(3).setZero();
    }
    return f;
  }

  // Waits until the subscriber sees `id`'s description (resending it: PUB/SUB
  // drops what is published before the subscription arrives).
  static void Handshake(client::Producer& producer, client::Subscriber& sub,
                        const streaming::StreamInfo& info, uint64_t epoch) {
    for (int attempt = 0; attempt < 50; ++attempt) {
      ASSERT_TRUE(producer.SendDescription(info, epoch).ok());
      auto event = sub.Receive(100ms);
      ASSERT_TRUE(event.ok());
      while (event.ok() && *event) {
        if ((*event)->description()) return;
        event = sub.Receive(0ms);
      }
      std::this_thread::sleep_for(1100ms);  // republish is rate limited to 1/s
    }
    FAIL() << "no description came back";
  }

  DaemonConfig config_;
  std::unique_ptr<Daemon> daemon_;
  std::thread thread_;
};

TEST_F(DaemonTest, ReplaysAStreamCompletelyInOrder) {
  StartDaemon();
  auto producer = client::Producer::Connect(daemon_->bound_ingest());
  ASSERT_TRUE(producer.ok());
  auto sub = client::Subscriber::Connect(daemon_->bound_publish(), "walk");
  ASSERT_TRUE(sub.ok());
  const auto info = Info("walk", 5);
  Handshake(*producer, *sub, info, 1);
  constexpr int kFrames = 300;
  for (int q = 0; q < kFrames; ++q) ASSERT_TRUE(producer->SendFrame("walk", 1, MakeFrame(q, 5)).ok());
  ASSERT_TRUE(producer->SendEnd("walk", 1, kFrames - 1).ok());
  std::vector<uint64_t> got;
  bool ended = false;
  while (!ended) {
    auto event = sub->Receive(5000ms);
    ASSERT_TRUE(event.ok());
    ASSERT_TRUE(event->has_value()) << "timed out after " << got.size() << " frames";
    if (const auto* f = (*event)->frame()) {
      const auto expect = MakeFrame(f->frame.input.sequence, 5);
      for (int m = 0; m < 5; ++m) {
        if (!expect.observed[m]) continue;
        for (int c = 0; c < 3; ++c)
          ASSERT_EQ(f->frame.position_mm[3 * m + c], expect.position_mm[3 * m + c]);
      }
      EXPECT_GT(f->timing.publish_time_ns, 0);
      EXPECT_GE(f->timing.publish_time_ns, f->timing.receive_time_ns);
      got.push_back(f->frame.input.sequence);
    } else if (const auto* e = (*event)->ended()) {
      EXPECT_EQ(e->reason, "end of stream");
      EXPECT_EQ(e->frames_published, uint64_t(kFrames));
      ended = true;
    }
  }
  ASSERT_EQ(got.size(), size_t(kFrames));
  for (int q = 0; q < kFrames; ++q) EXPECT_EQ(got[q], uint64_t(q));

  auto control = client::ControlClient::Connect(daemon_->bound_control());
  ASSERT_TRUE(control.ok());
  auto status = control->Status("walk");
  ASSERT_TRUE(status.ok()) << status.status().ToString();
  ASSERT_EQ(status->streams_size(), 1);
  const auto& s = status->streams(0);
  EXPECT_EQ(s.frames_in(), uint64_t(kFrames));
  EXPECT_EQ(s.frames_out(), uint64_t(kFrames));
  EXPECT_EQ(s.added_latency().count(), uint64_t(kFrames));
  EXPECT_EQ(s.release_latency().count(), uint64_t(kFrames));  // causal: each released by itself
  EXPECT_EQ(s.state(), "ended");
  EXPECT_FALSE(control->Status("nope").ok());
}

TEST_F(DaemonTest, CountsMalformedAndUnknownWithoutDisturbingAStream) {
  StartDaemon();
  auto producer = client::Producer::Connect(daemon_->bound_ingest());
  ASSERT_TRUE(producer.ok());
  auto sub = client::Subscriber::Connect(daemon_->bound_publish(), "a");
  ASSERT_TRUE(sub.ok());
  const auto info = Info("a", 4);
  Handshake(*producer, *sub, info, 3);
  const std::string junk = "\xff\xff\xff not a protobuf";
  for (int q = 0; q < 50; ++q) {
    ASSERT_TRUE(producer->SendFrame("a", 3, MakeFrame(q, 4)).ok());
    ASSERT_TRUE(producer->SendRaw(junk.data(), junk.size()).ok());
    ASSERT_TRUE(producer->SendFrame("other", 3, MakeFrame(q, 4)).ok());
    ASSERT_TRUE(producer->SendFrame("a", 3, MakeFrame(q, 6)).ok());  // wrong marker count
  }
  ASSERT_TRUE(producer->SendEnd("a", 3, 49).ok());
  int frames = 0;
  for (;;) {
    auto event = sub->Receive(5000ms);
    ASSERT_TRUE(event.ok() && event->has_value());
    if ((*event)->frame()) ++frames;
    if ((*event)->ended()) break;
  }
  EXPECT_EQ(frames, 50);
  auto control = client::ControlClient::Connect(daemon_->bound_control());
  auto status = control->Status("");
  ASSERT_TRUE(status.ok());
  std::map<std::string, uint64_t> global;
  for (const auto& r : status->rejects()) global[r.cause()] = r.count();
  EXPECT_EQ(global["malformed"], 50u);
  EXPECT_EQ(global["unknown_stream"], 50u);
  ASSERT_EQ(status->streams_size(), 1);
  std::map<std::string, uint64_t> per_stream;
  for (const auto& r : status->streams(0).rejects()) per_stream[r.cause()] = r.count();
  EXPECT_EQ(per_stream["marker_count"], 50u);
  EXPECT_EQ(status->streams(0).frames_out(), 50u);
}

TEST_F(DaemonTest, StopDrainsHeldFrames) {
  config_.lookahead_ms = 100;  // 10 frames held
  StartDaemon();
  auto producer = client::Producer::Connect(daemon_->bound_ingest());
  auto sub = client::Subscriber::Connect(daemon_->bound_publish(), "d");
  ASSERT_TRUE(producer.ok() && sub.ok());
  Handshake(*producer, *sub, Info("d", 3), 1);
  for (int q = 0; q < 30; ++q) ASSERT_TRUE(producer->SendFrame("d", 1, MakeFrame(q, 3)).ok());
  // Wait until the 20 releasable frames are out, then stop: the 10 held follow.
  int frames = 0;
  while (frames < 20) {
    auto event = sub->Receive(5000ms);
    ASSERT_TRUE(event.ok() && event->has_value());
    if ((*event)->frame()) ++frames;
  }
  daemon_->RequestStop();
  std::string reason;
  for (;;) {
    auto event = sub->Receive(5000ms);
    ASSERT_TRUE(event.ok() && event->has_value());
    if ((*event)->frame()) ++frames;
    if (const auto* e = (*event)->ended()) {
      reason = e->reason;
      break;
    }
  }
  EXPECT_EQ(frames, 30);
  EXPECT_EQ(reason, "shutdown");
}

TEST_F(DaemonTest, ResetOverControlFlushesTheStream) {
  config_.lookahead_ms = 100;
  StartDaemon();
  auto producer = client::Producer::Connect(daemon_->bound_ingest());
  auto sub = client::Subscriber::Connect(daemon_->bound_publish(), "r");
  ASSERT_TRUE(producer.ok() && sub.ok());
  Handshake(*producer, *sub, Info("r", 3), 1);
  for (int q = 0; q < 15; ++q) ASSERT_TRUE(producer->SendFrame("r", 1, MakeFrame(q, 3)).ok());
  int frames = 0;
  while (frames < 5) {
    auto event = sub->Receive(5000ms);
    ASSERT_TRUE(event.ok() && event->has_value());
    if ((*event)->frame()) ++frames;
  }
  auto control = client::ControlClient::Connect(daemon_->bound_control());
  auto reset = control->Reset("r");
  ASSERT_TRUE(reset.ok()) << reset.status().ToString();
  EXPECT_EQ(reset->frames_flushed(), 10u);
  EXPECT_FALSE(control->Reset("unknown").ok());
}

TEST_F(DaemonTest, FullStreamTableForgetsEndedStreamsAndRejectsBeyond) {
  config_.max_streams = 2;
  StartDaemon();
  auto producer = client::Producer::Connect(daemon_->bound_ingest());
  auto sub = client::Subscriber::Connect(daemon_->bound_publish());
  ASSERT_TRUE(producer.ok() && sub.ok());
  Handshake(*producer, *sub, Info("a", 2), 1);
  ASSERT_TRUE(producer->SendEnd("a", 1, 0).ok());
  ASSERT_TRUE(producer->SendDescription(Info("b", 2), 1).ok());
  // Wait for a's end and b's start to be processed.
  bool a_ended = false, b_started = false;
  while (!(a_ended && b_started)) {
    auto event = sub->Receive(5000ms);
    ASSERT_TRUE(event.ok() && event->has_value());
    if (const auto* e = (*event)->ended()) a_ended |= e->stream_id == "a";
    if (const auto* d = (*event)->description()) b_started |= d->info.stream_id == "b";
  }
  ASSERT_TRUE(producer->SendDescription(Info("c", 2), 1).ok());  // replaces ended "a"
  ASSERT_TRUE(producer->SendDescription(Info("d", 2), 1).ok());  // b and c live: refused
  auto control = client::ControlClient::Connect(daemon_->bound_control());
  std::map<std::string, uint64_t> global;
  std::set<std::string> ids;
  for (int i = 0; i < 100 && global["too_many_streams"] == 0; ++i) {
    std::this_thread::sleep_for(20ms);
    auto status = control->Status("");
    ASSERT_TRUE(status.ok());
    ids.clear();
    for (const auto& st : status->streams()) ids.insert(st.stream_id());
    for (const auto& r : status->rejects()) global[r.cause()] = r.count();
  }
  EXPECT_EQ(global["too_many_streams"], 1u);
  EXPECT_EQ(ids, (std::set<std::string>{"b", "c"}));
}

// A stream whose session would take the sessions' memory past
// --max-memory-mb is refused and counted; the stream that fits is untouched,
// and what an ended stream held is given back for the next one.
TEST_F(DaemonTest, MemoryBudgetRefusesAStreamThatDoesNotFitAndTheOthersGoOn) {
  config_.max_memory_mb = 16;
  auto options = config_.SessionOptionsForRate(100);
  ASSERT_TRUE(options.ok());
  StreamProcessorOptions processor;  // as the daemon makes them
  processor.reorder_frames = config_.reorder_frames;
  processor.queue_frames = config_.stream_queue_frames;
  const uint64_t small_queue = QueueMemoryBytes(5, config_.stream_queue_frames);
  const uint64_t small = MemoryShareOf(5, *options, processor).total;
  ASSERT_GT(small, streaming::SessionMemoryBytes(5, *options) + small_queue);
  ASSERT_LT(small, uint64_t{8} << 20);
  ASSERT_GT(streaming::SessionMemoryBytes(600, *options), uint64_t{16} << 20);
  StartDaemon();
  auto producer = client::Producer::Connect(daemon_->bound_ingest());
  auto sub = client::Subscriber::Connect(daemon_->bound_publish());
  auto control = client::ControlClient::Connect(daemon_->bound_control());
  ASSERT_TRUE(producer.ok() && sub.ok() && control.ok());
  Handshake(*producer, *sub, Info("walk", 5), 1);
  ASSERT_TRUE(producer->SendDescription(Info("big", 600), 1).ok());
  constexpr int kFrames = 300;
  for (int q = 0; q < kFrames; ++q) {
    ASSERT_TRUE(producer->SendFrame("walk", 1, MakeFrame(q, 5)).ok());
    if (q % 100 == 0) {
      ASSERT_TRUE(producer->SendFrame("big", 1, MakeFrame(q, 600)).ok());
    }
  }
  std::vector<uint64_t> got;
  std::set<std::string> described;
  while (got.size() < size_t(kFrames)) {
    auto event = sub->Receive(5000ms);
    ASSERT_TRUE(event.ok() && event->has_value()) << "timed out after " << got.size() << " frames";
    if (const auto* d = (*event)->description()) described.insert(d->info.stream_id);
    const auto* f = (*event)->frame();
    if (!f) continue;
    ASSERT_EQ(f->stream_id, "walk");
    const auto expect = MakeFrame(f->frame.input.sequence, 5);
    for (int m = 0; m < 5; ++m) {
      if (!expect.observed[m]) continue;
      for (int c = 0; c < 3; ++c) ASSERT_EQ(f->frame.position_mm[3 * m + c], expect.position_mm[3 * m + c]);
    }
    got.push_back(f->frame.input.sequence);
  }
  for (int q = 0; q < kFrames; ++q) ASSERT_EQ(got[q], uint64_t(q));
  EXPECT_EQ(described.count("big"), 0u);

  // big's frames are counted against it (it has no epoch), walk holds its share.
  // The publisher counts a frame once its send returned, which can be after
  // the subscriber got it: the status is read once it counts them all.
  auto status = control->Status("");
  for (int i = 0; i < 250 && status.ok(); ++i) {
    bool all_out = false;
    for (const auto& st : status->streams())
      all_out |= st.stream_id() == "walk" && st.frames_out() == uint64_t(kFrames);
    if (all_out) break;
    std::this_thread::sleep_for(20ms);
    status = control->Status("");
  }
  ASSERT_TRUE(status.ok()) << status.status().ToString();
  EXPECT_EQ(status->memory_budget_bytes(), uint64_t{16} << 20);
  EXPECT_EQ(status->memory_reserved_bytes(), small);
  std::map<std::string, std::map<std::string, uint64_t>> rejects;
  for (const auto& st : status->streams()) {
    for (const auto& r : st.rejects()) rejects[st.stream_id()][r.cause()] = r.count();
    if (st.stream_id() == "walk") {
      EXPECT_EQ(st.memory_bytes(), small);
      EXPECT_EQ(st.queue_memory_bytes(), small_queue);
      EXPECT_EQ(st.frames_out(), uint64_t(kFrames));
    }
    if (st.stream_id() == "big") {
      EXPECT_EQ(st.memory_bytes(), 0u);
    }
  }
  EXPECT_EQ(rejects["big"]["memory_budget"], 1u);
  EXPECT_EQ(rejects["big"]["unknown_stream"], 3u);
  EXPECT_TRUE(rejects["walk"].empty());

  // walk ends: its share comes back, and a stream that fits in it starts.
  ASSERT_TRUE(producer->SendEnd("walk", 1, kFrames - 1).ok());
  for (int i = 0; i < 250; ++i) {
    std::this_thread::sleep_for(20ms);
    status = control->Status("");
    ASSERT_TRUE(status.ok());
    if (status->memory_reserved_bytes() == 0) break;
  }
  EXPECT_EQ(status->memory_reserved_bytes(), 0u);
  Handshake(*producer, *sub, Info("next", 5), 1);
  status = control->Status("next");
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status->memory_reserved_bytes(), small);
}

// A frame whose stream has nothing queued or running is run by the ingest
// thread itself (--inline-frames 1, the default): of frames sent one at a
// time, each awaited, nearly all go that way, and come back as through a
// worker (in order, observed values bit for bit). With --inline-frames 0 none
// does.
TEST_F(DaemonTest, AnIdleStreamsFrameIsRunByTheIngestThreadUnlessTurnedOff) {
  for (const int inline_frames : {1, 0}) {
    SCOPED_TRACE("inline-frames " + std::to_string(inline_frames));
    config_.inline_frames = inline_frames;
    StartDaemon();
    auto producer = client::Producer::Connect(daemon_->bound_ingest());
    auto sub = client::Subscriber::Connect(daemon_->bound_publish());
    auto control = client::ControlClient::Connect(daemon_->bound_control());
    ASSERT_TRUE(producer.ok() && sub.ok() && control.ok());
    Handshake(*producer, *sub, Info("one", 5), 1);
    constexpr int kFrames = 40;
    for (int q = 0; q < kFrames; ++q) {
      ASSERT_TRUE(producer->SendFrame("one", 1, MakeFrame(q, 5)).ok());
      const streaming::Frame expect = MakeFrame(q, 5);
      for (;;) {
        auto event = sub->Receive(5000ms);
        ASSERT_TRUE(event.ok() && event->has_value()) << "frame " << q << " never came back";
        const auto* f = (*event)->frame();
        if (!f) continue;
        ASSERT_EQ(f->frame.input.sequence, uint64_t(q));
        for (int m = 0; m < 5; ++m) {
          if (!expect.observed[m]) continue;
          for (int c = 0; c < 3; ++c)
            ASSERT_EQ(f->frame.position_mm[3 * m + c], expect.position_mm[3 * m + c]);
        }
        break;
      }
    }
    auto status = control->Status("");
    ASSERT_TRUE(status.ok()) << status.status().ToString();
    // Nearly all: a frame can still find its stream's queue finishing the
    // task that published the frame before it (or an idle check).
    if (inline_frames) {
      EXPECT_GE(status->frames_run_by_ingest(), uint64_t(kFrames / 2));
      EXPECT_LE(status->frames_run_by_ingest(), uint64_t(kFrames));
    } else {
      EXPECT_EQ(status->frames_run_by_ingest(), 0u);
    }
    EXPECT_EQ(status->ingest_takeovers(), 0u);
    daemon_->RequestStop();
    thread_.join();
    daemon_.reset();
  }
}

// The engine's session, except that its first push waits for `gate`: the
// stream's worker is stuck there while the test fills the stream's queue.
class GatedSession : public streaming::Session {
 public:
  GatedSession(std::unique_ptr<streaming::Session> inner, std::shared_future<void> gate)
      : inner_(std::move(inner)), gate_(std::move(gate)) {}
  Status Push(const streaming::Frame& frame, std::vector<streaming::RepairedFrame>* ready) override {
    if (gate_.valid()) gate_.wait();
    return inner_->Push(frame, ready);
  }
  void Flush(std::vector<streaming::RepairedFrame>* ready) override { inner_->Flush(ready); }
  bool FlushOne(std::vector<streaming::RepairedFrame>* ready) override { return inner_->FlushOne(ready); }
  void Reset() override { inner_->Reset(); }
  std::unique_ptr<streaming::WindowSolveJob> TakeWindowSolve() override { return inner_->TakeWindowSolve(); }
  void AdoptWindowSolve(std::unique_ptr<streaming::WindowSolveJob> job) override {
    inner_->AdoptWindowSolve(std::move(job));
  }
  const streaming::SessionCounters& counters() const override { return inner_->counters(); }
  const streaming::StreamInfo& info() const override { return inner_->info(); }
  const streaming::SessionOptions& options() const override { return inner_->options(); }
  int pending_frames() const override { return inner_->pending_frames(); }

 private:
  std::unique_ptr<streaming::Session> inner_;
  std::shared_future<void> gate_;
};

// The engine's session, except that the first window solve it hands out
// waits for `gate` before it runs (and says when it started): a solve held
// running while the test ends its stream.
class GatedSolveJob : public streaming::WindowSolveJob {
 public:
  GatedSolveJob(std::unique_ptr<streaming::WindowSolveJob> inner, std::shared_future<void> gate,
                std::promise<void>* started)
      : inner_(std::move(inner)), gate_(std::move(gate)), started_(started) {}
  void Run() override {
    started_->set_value();
    gate_.wait();
    inner_->Run();
  }
  uint64_t adopt_at_frame() const override { return inner_->adopt_at_frame(); }
  std::unique_ptr<streaming::WindowSolveJob> inner_;

 private:
  std::shared_future<void> gate_;
  std::promise<void>* started_;
};

class SolveGatedSession : public GatedSession {
 public:
  SolveGatedSession(std::unique_ptr<streaming::Session> inner, std::shared_future<void> gate,
                    std::promise<void>* started)
      : GatedSession(std::move(inner), {}), solve_gate_(std::move(gate)), started_(started) {}
  std::unique_ptr<streaming::WindowSolveJob> TakeWindowSolve() override {
    auto job = GatedSession::TakeWindowSolve();
    if (!job || !started_) return job;
    return std::make_unique<GatedSolveJob>(std::move(job), solve_gate_, std::exchange(started_, nullptr));
  }
  void AdoptWindowSolve(std::unique_ptr<streaming::WindowSolveJob> job) override {
    if (auto* gated = dynamic_cast<GatedSolveJob*>(job.get())) job = std::move(gated->inner_);
    GatedSession::AdoptWindowSolve(std::move(job));
  }

 private:
  std::shared_future<void> solve_gate_;
  std::promise<void>* started_;
};

// A budget that holds one stream of 200 markers and less than its window
// solve's part besides: stream a ends while its solve runs (held by a gate),
// and stream b, as large, is described at once. b does not fit until a's
// solve gives its part back, so it waits (its own worker only) and starts when
// the gate opens, instead of being refused `memory_budget`; its frames come
// back complete and in order.
TEST_F(DaemonTest, AStreamThatFitsOnceAnEndedStreamsSolveFinishesWaitsForIt) {
  constexpr int kMarkers = 200;
  auto options = config_.SessionOptionsForRate(100);
  ASSERT_TRUE(options.ok());
  StreamProcessorOptions processor;  // as the daemon makes them
  processor.reorder_frames = config_.reorder_frames;
  processor.queue_frames = config_.stream_queue_frames;
  const uint64_t share = MemoryShareOf(kMarkers, *options, processor).total;
  const uint64_t solve = streaming::WindowSolveMemoryBytes(kMarkers, *options);
  config_.max_memory_mb = static_cast<int64_t>((share + (uint64_t{1} << 20) - 1) >> 20);
  ASSERT_LT(uint64_t(config_.max_memory_mb) << 20, share + solve) << "the solve's part must keep b out";
  config_.memory_wait_ms = 60000;
  std::promise<void> open, started;
  std::shared_future<void> gate = open.get_future().share();
  struct Opener {  // opens the gate on every way out of the test
    std::promise<void>* p;
    bool opened = false;
    void Open() {
      if (!opened) p->set_value();
      opened = true;
    }
    ~Opener() { Open(); }
  } opener{&open};
  StartDaemon([&](const streaming::StreamInfo& info, const streaming::SessionOptions& o)
                  -> Result<std::unique_ptr<streaming::Session>> {
    auto made = streaming::Session::Create(info, o);
    if (!made.ok() || info.stream_id != "a") return made;
    return std::unique_ptr<streaming::Session>(new SolveGatedSession(std::move(made).value(), gate, &started));
  });
  auto producer = client::Producer::Connect(daemon_->bound_ingest());
  auto sub = client::Subscriber::Connect(daemon_->bound_publish());
  auto control = client::ControlClient::Connect(daemon_->bound_control());
  ASSERT_TRUE(producer.ok() && sub.ok() && control.ok());
  Handshake(*producer, *sub, Info("a", kMarkers), 1);
  std::future<void> solve_started = started.get_future();
  uint64_t q = 0;
  for (; q < 5000 && solve_started.wait_for(0ms) != std::future_status::ready; ++q) {
    ASSERT_TRUE(producer->SendFrame("a", 1, MakeFrame(q, kMarkers)).ok());
    if (q % 50 == 49) solve_started.wait_for(20ms);
  }
  ASSERT_EQ(solve_started.wait_for(10s), std::future_status::ready) << "a took no window solve";
  ASSERT_TRUE(producer->SendEnd("a", 1, q - 1).ok());
  // a's share comes back but for its running solve's part.
  auto status = control->Status("");
  for (int i = 0; i < 500; ++i) {
    status = control->Status("");
    ASSERT_TRUE(status.ok());
    if (status->memory_reserved_bytes() < share) break;
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_GT(status->memory_reserved_bytes(), 0u);
  ASSERT_LT(status->memory_reserved_bytes(), share);
  EXPECT_EQ(status->memory_lingering_bytes(), status->memory_reserved_bytes());
  ASSERT_TRUE(producer->SendDescription(Info("b", kMarkers), 1).ok());
  // b waits: described, not started, not refused (given a moment to reach its worker).
  std::this_thread::sleep_for(200ms);
  status = control->Status("b");
  ASSERT_TRUE(status.ok());
  ASSERT_EQ(status->streams_size(), 1);
  EXPECT_EQ(status->streams(0).memory_bytes(), 0u);
  for (const auto& r : status->streams(0).rejects()) EXPECT_NE(r.cause(), "memory_budget");
  opener.Open();
  // b's description comes back once it started; then its frames.
  bool described = false;
  for (int i = 0; i < 200 && !described; ++i) {
    auto event = sub->Receive(100ms);
    ASSERT_TRUE(event.ok());
    if (event->has_value())
      if (const auto* d = (*event)->description()) described = d->info.stream_id == "b";
  }
  ASSERT_TRUE(described) << "b never started";
  constexpr int kFrames = 50;
  for (int f = 0; f < kFrames; ++f) ASSERT_TRUE(producer->SendFrame("b", 1, MakeFrame(f, kMarkers)).ok());
  std::vector<uint64_t> got;
  while (got.size() < size_t(kFrames)) {
    auto event = sub->Receive(5000ms);
    ASSERT_TRUE(event.ok() && event->has_value()) << "timed out after " << got.size() << " frames";
    const auto* f = (*event)->frame();
    if (!f || f->stream_id != "b") continue;
    got.push_back(f->frame.input.sequence);
  }
  for (int f = 0; f < kFrames; ++f) ASSERT_EQ(got[f], uint64_t(f));
  status = control->Status("b");
  ASSERT_TRUE(status.ok());
  ASSERT_EQ(status->streams_size(), 1);
  EXPECT_EQ(status->streams(0).memory_bytes(), share);
  EXPECT_TRUE(status->streams(0).rejects().empty());
  EXPECT_EQ(status->memory_lingering_bytes(), 0u);
}

// A stream's queue holds at most its share of the memory budget in bytes,
// whatever its frames claim: 300 frames of 2000 markers for a stream
// described with 5 (each about 66 KB queued; 4096 of them would be 270 MB)
// while its worker is stuck. What does not fit is rejected `overloaded`, the
// rest `marker_count` once the worker goes on, and a stream alongside loses
// nothing.
TEST_F(DaemonTest, AStreamsQueueHoldsNoMoreBytesThanItsShare) {
  config_.worker_threads = 2;
  config_.overload_wait_ms = 100;
  std::promise<void> open;
  std::shared_future<void> gate = open.get_future().share();
  struct Opener {  // opens the gate on every way out of the test
    std::promise<void>* p;
    ~Opener() {
      if (p) p->set_value();
    }
  } opener{&open};
  StartDaemon([gate](const streaming::StreamInfo& info, const streaming::SessionOptions& options)
                  -> Result<std::unique_ptr<streaming::Session>> {
    auto made = streaming::Session::Create(info, options);
    if (!made.ok() || info.stream_id != "slow") return made;
    return std::unique_ptr<streaming::Session>(new GatedSession(std::move(made).value(), gate));
  });
  auto producer = client::Producer::Connect(daemon_->bound_ingest());
  auto sub = client::Subscriber::Connect(daemon_->bound_publish());
  auto control = client::ControlClient::Connect(daemon_->bound_control());
  ASSERT_TRUE(producer.ok() && sub.ok() && control.ok());
  Handshake(*producer, *sub, Info("walk", 5), 1);
  Handshake(*producer, *sub, Info("slow", 5), 1);
  // slow's description has started its session, and the worker that ran it
  // has let its queue go, so that its first frame finds the stream idle and
  // the ingest thread runs it (below; the description came back may have
  // been walk's again, and the worker still finishing it).
  for (int i = 0; i < 250; ++i) {
    auto status = control->Status("slow");
    if (status.ok() && status->streams_size() == 1 && status->streams(0).memory_bytes() > 0) break;
    std::this_thread::sleep_for(20ms);
  }
  std::this_thread::sleep_for(50ms);
  ASSERT_TRUE(producer->SendFrame("slow", 1, MakeFrame(0, 5)).ok());  // its worker waits in it
  constexpr int kBig = 300, kWalk = 200;  // kWalk <= kBig
  for (int q = 0; q < kWalk; ++q) {
    ASSERT_TRUE(producer->SendFrame("walk", 1, MakeFrame(q, 5)).ok());
    ASSERT_TRUE(producer->SendFrame("slow", 1, MakeFrame(q + 1, 2000)).ok());
  }
  for (int q = kWalk; q < kBig; ++q) ASSERT_TRUE(producer->SendFrame("slow", 1, MakeFrame(q + 1, 2000)).ok());

  const uint64_t cap = QueueMemoryBytes(5, config_.stream_queue_frames) + kQueueFloorBytes;
  auto slow_stats = [&]() -> mend::v1::StreamStats {
    auto status = control->Status("slow");
    EXPECT_TRUE(status.ok()) << status.status().ToString();
    return status.ok() && status->streams_size() == 1 ? status->streams(0) : mend::v1::StreamStats();
  };
  auto rejects_of = [](const mend::v1::StreamStats& st, const std::string& cause) {
    for (const auto& r : st.rejects())
      if (r.cause() == cause) return r.count();
    return uint64_t{0};
  };
  // While the worker is stuck: the queue holds what fits, the rest is rejected.
  mend::v1::StreamStats st;
  for (int i = 0; i < 500; ++i) {
    st = slow_stats();
    if (st.queue_bytes() + rejects_of(st, "overloaded") * QueuedFrameBytes(2000) >=
        uint64_t{kBig} * QueuedFrameBytes(2000))
      break;
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_EQ(st.queue_memory_bytes(), QueueMemoryBytes(5, config_.stream_queue_frames));
  EXPECT_GT(st.queue_bytes(), cap / 2) << st.DebugString();
  EXPECT_LE(st.queue_bytes(), cap);
  const uint64_t overloaded = rejects_of(st, "overloaded");
  EXPECT_EQ(overloaded, kBig - st.queue_bytes() / QueuedFrameBytes(2000));
  EXPECT_GT(overloaded, uint64_t{kBig} / 2);

  // walk went on meanwhile, complete and in order.
  std::vector<uint64_t> got;
  while (got.size() < size_t(kWalk)) {
    auto event = sub->Receive(5000ms);
    ASSERT_TRUE(event.ok() && event->has_value()) << "timed out after " << got.size() << " frames";
    const auto* f = (*event)->frame();
    if (!f) continue;
    ASSERT_EQ(f->stream_id, "walk");
    got.push_back(f->frame.input.sequence);
  }
  for (int q = 0; q < kWalk; ++q) ASSERT_EQ(got[q], uint64_t(q));
  // slow's first frame found its stream idle, so the ingest thread ran it
  // (--inline-frames) and is stuck in it: walk's frames got through because
  // a new ingest thread took the socket over.
  auto global = control->Status("");
  ASSERT_TRUE(global.ok());
  EXPECT_GE(global->ingest_takeovers(), 1u);

  // The worker goes on: the queued frames are rejected for their shape.
  open.set_value();
  opener.p = nullptr;
  for (int i = 0; i < 500; ++i) {
    st = slow_stats();
    if (st.queue_bytes() == 0 && rejects_of(st, "marker_count") + overloaded >= uint64_t{kBig}) break;
    std::this_thread::sleep_for(20ms);
  }
  EXPECT_EQ(st.queue_bytes(), 0u);
  EXPECT_EQ(rejects_of(st, "marker_count") + rejects_of(st, "overloaded"), uint64_t{kBig});
  EXPECT_EQ(st.frames_in(), 1u);
}

}  // namespace
}  // namespace mend::server
