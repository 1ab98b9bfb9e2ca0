// Soak: 8 streams at once at full speed through a real mendd, over a million
// frames in all (the bundled 85_02 recording, 810 frames x 41 markers, sent
// over and over with occlusions cut in, sequence numbers continuing). Per
// stream every frame comes out exactly once, in order, observed values bit for
// bit, missing markers never reported observed; mendd's resident memory after
// the run stays within a fixed bound of what it was after the warm-up.
//
// Prints one line for the record:
//   SOAK frames=N streams=8 seconds=S frames_per_s=R rss_start_kib=A rss_end_kib=B hwm_kib=C ...
// (the time is printed, never asserted). "Full speed": each producer sends as
// fast as mendd takes its frames, at most kInFlight ahead of the subscriber. MEND_SOAK_FRAMES=N overrides the
// total (rounded up to whole recordings per stream) for a quicker local run.
#include <gtest/gtest.h>

#include <atomic>
#include <bit>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "client/control_client.h"
#include "client/producer.h"
#include "client/subscriber.h"
#include "mendd_process.h"
#include "streaming/occlusion.h"
#include "tests/under_sanitizer.h"

namespace mend::integration {
namespace {

using namespace std::chrono_literals;

using mend::testing::kUnderSanitizer;

constexpr int kStreams = 8;
constexpr int kVariants = 4;        // occlusion patterns, one per loop in turn
constexpr int64_t kRssBoundKib = 64 * 1024;  // growth allowed from warm-up to the end
// A producer runs at most this many frames ahead of what the subscriber has
// received of its stream. ZeroMQ's PUB drops for a subscriber whose queue
// (--publish-hwm, default 10000) is full, and a subscriber on this loaded
// 2-core machine can be starved for a moment; with 8 x 1000 < 10000 frames in
// flight it never loses one, so any loss is mendd's.
constexpr uint64_t kInFlight = 1000;

// VmRSS and VmHWM of `pid` in KiB (0 if unreadable).
struct Memory {
  int64_t rss_kib = 0;
  int64_t hwm_kib = 0;
};
Memory ReadMemory(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  Memory m;
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) m.rss_kib = std::atoll(line.c_str() + 6);
    if (line.rfind("VmHWM:", 0) == 0) m.hwm_kib = std::atoll(line.c_str() + 6);
  }
  return m;
}

// One occlusion pattern of the recording, as the producer sends it and the
// subscriber expects it back.
struct Variant {
  std::vector<streaming::Frame> frames;  // sequence and capture time set per send
  std::vector<float> position;           // frames x 3 * markers, float32 as on the wire
  std::vector<uint8_t> observed;         // frames x markers
};

// What the verifying subscriber saw of one stream.
struct StreamTally {
  uint64_t frames = 0;
  uint64_t out_of_order = 0;
  uint64_t wrong_values = 0;   // observed marker changed, or missing one reported observed
  uint64_t ended_published = 0;
  bool ended = false;
  std::string first_problem;
};

TEST(MenddSoakSlow, EightStreamsOfAMillionFramesArriveCompleteWithFlatMemory) {
  auto motion = LoadForStreaming(BundledRecording());
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  const int frames_per_loop = motion->frame_count();
  const int markers = motion->marker_count();
  int64_t total_wanted = 1'000'000;
  if (const char* env = std::getenv("MEND_SOAK_FRAMES")) total_wanted = std::atoll(env);
  const int loops = static_cast<int>(
      (total_wanted + int64_t(kStreams) * frames_per_loop - 1) / (int64_t(kStreams) * frames_per_loop));
  const uint64_t per_stream = uint64_t(loops) * uint64_t(frames_per_loop);
  const uint64_t total = per_stream * kStreams;

  std::vector<Variant> variants(kVariants);
  const streaming::OcclusionProtocol protocols[kVariants] = {
      streaming::OcclusionProtocol::kShort, streaming::OcclusionProtocol::kLong,
      streaming::OcclusionProtocol::kBurst, streaming::OcclusionProtocol::kFlicker};
  for (int v = 0; v < kVariants; ++v) {
    auto mask = streaming::CutOcclusions(motion->observed, motion->rate_hz, protocols[v], 100 + v);
    ASSERT_TRUE(mask.ok()) << mask.status().ToString();
    Variant& var = variants[size_t(v)];
    for (int f = 0; f < frames_per_loop; ++f) {
      streaming::Frame frame = motion->FrameAt(f);
      for (int m = 0; m < markers; ++m) {
        const bool seen = (*mask)(f, m);
        frame.observed[size_t(m)] = seen ? 1 : 0;
        if (!seen) frame.position_mm.segment<3>(3 * m).setZero();
        var.observed.push_back(seen ? 1 : 0);
        for (int k = 0; k < 3; ++k) var.position.push_back(static_cast<float>(frame.position_mm[3 * m + k]));
      }
      var.frames.push_back(std::move(frame));
    }
  }

  // Daemon defaults for lookahead (0), window, method, workers and queues.
  auto daemon = Mendd::Start({"--log-level", "warn"});
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  const pid_t pid = daemon->process().pid();

  // The verifying subscriber: keeps counts only (a million frames would not
  // fit a collector), checks each frame against the variant it came from.
  std::vector<StreamTally> tallies(kStreams);
  std::vector<std::atomic<uint64_t>> received_of(kStreams);
  std::mutex mu;
  std::atomic<uint64_t> received{0};
  std::atomic<bool> probe_seen{false}, stop{false};
  std::atomic<uint64_t> subscriber_errors{0};
  client::SubscriberOptions sub_options;
  sub_options.receive_high_water_mark = 200'000;
  auto subscriber = client::Subscriber::Connect(daemon->publish(), "", sub_options);
  ASSERT_TRUE(subscriber.ok());
  std::thread reader([&, sub = std::move(*subscriber)]() mutable {
    client::PublishEvent event;
    while (!stop.load()) {
      auto got = sub.ReceiveInto(50ms, &event);
      if (!got.ok()) {
        ++subscriber_errors;
        continue;
      }
      if (!*got) continue;
      if (event.topic.rfind("soak-", 0) != 0) {
        if (event.description()) probe_seen = true;
        continue;
      }
      const int s = std::atoi(event.topic.c_str() + 5);
      if (s < 0 || s >= kStreams) continue;
      StreamTally& t = tallies[size_t(s)];
      if (const auto* e = event.ended()) {
        std::lock_guard lock(mu);
        t.ended = true;
        t.ended_published = e->frames_published;
        continue;
      }
      const auto* pf = event.frame();
      if (!pf) continue;
      const streaming::RepairedFrame& r = pf->frame;
      const uint64_t seq = r.input.sequence;
      std::lock_guard lock(mu);
      if (seq != t.frames) {
        if (t.first_problem.empty())
          t.first_problem = "sequence " + std::to_string(seq) + " where " + std::to_string(t.frames) +
                            " was due";
        ++t.out_of_order;
      }
      const uint64_t loop = seq / uint64_t(frames_per_loop);
      const int f = static_cast<int>(seq % uint64_t(frames_per_loop));
      const Variant& var = variants[size_t(loop % kVariants)];
      bool bad = r.state.size() != size_t(markers) || r.position_mm.size() != 3 * markers;
      for (int m = 0; !bad && m < markers; ++m) {
        const size_t at = size_t(f) * size_t(markers) + size_t(m);
        const bool observed_out = r.state[size_t(m)] == streaming::MarkerState::kObserved;
        if (!var.observed[at]) {
          bad = observed_out;
          continue;
        }
        if (!observed_out) {
          bad = true;
          break;
        }
        for (int k = 0; k < 3; ++k)
          if (std::bit_cast<uint32_t>(static_cast<float>(r.position_mm[3 * m + k])) !=
              std::bit_cast<uint32_t>(var.position[3 * at + size_t(k)]))
            bad = true;
      }
      if (bad) {
        ++t.wrong_values;
        if (t.first_problem.empty()) t.first_problem = "values of sequence " + std::to_string(seq);
      }
      ++t.frames;
      ++received;
      received_of[size_t(s)].fetch_add(1);
    }
  });

  // Handshake: throwaway descriptions until the subscriber sees mendd's output.
  {
    auto probe_producer = client::Producer::Connect(daemon->ingest());
    ASSERT_TRUE(probe_producer.ok());
    streaming::StreamInfo probe;
    probe.labels = {"a"};
    probe.rate_hz = 100;
    for (int i = 0; i < 200 && !probe_seen.load(); ++i) {
      probe.stream_id = "probe-" + std::to_string(i);
      ASSERT_TRUE(probe_producer->SendDescription(probe, 1).ok());
      std::this_thread::sleep_for(50ms);
    }
    ASSERT_TRUE(probe_seen.load()) << "the subscriber never saw mendd's messages";
  }

  const auto t0 = std::chrono::steady_clock::now();
  const auto give_up = t0 + 30min;
  std::vector<std::thread> producers;
  std::atomic<int> send_failures{0};
  for (int s = 0; s < kStreams; ++s) {
    producers.emplace_back([&, s] {
      client::ProducerOptions options;
      options.linger_ms = 60000;
      options.send_timeout_ms = 60000;
      auto producer = client::Producer::Connect(daemon->ingest(), options);
      if (!producer.ok()) {
        ++send_failures;
        return;
      }
      streaming::StreamInfo info;
      info.stream_id = "soak-" + std::to_string(s);
      info.labels = motion->labels;
      info.rate_hz = motion->rate_hz;
      auto sent = producer->SendDescription(info, 1);
      if (!sent.ok() || !sent->has_value()) ++send_failures;
      for (uint64_t seq = 0; seq < per_stream; ++seq) {
        while (seq >= received_of[size_t(s)].load() + kInFlight && !stop.load() &&
               std::chrono::steady_clock::now() < give_up)
          std::this_thread::sleep_for(1ms);
        const uint64_t loop = seq / uint64_t(frames_per_loop);
        const streaming::Frame& frame = variants[size_t(loop % kVariants)]
                                      .frames[size_t(seq % uint64_t(frames_per_loop))];
        // The variants are shared by every thread: send a copy with this sequence.
        streaming::Frame copy;
        copy.sequence = seq;
        copy.capture_time_ns = static_cast<int64_t>(double(seq) * 1e9 / motion->rate_hz);
        copy.position_mm = frame.position_mm;
        copy.observed = frame.observed;
        sent = producer->SendFrame(info.stream_id, 1, copy);
        if (!sent.ok() || !sent->has_value()) {
          ++send_failures;
          return;
        }
      }
      sent = producer->SendEnd(info.stream_id, 1, per_stream - 1);
      if (!sent.ok() || !sent->has_value()) ++send_failures;
    });
  }

  // Warm-up: a twentieth of the frames (the sessions' windows and models,
  // the publisher's and ZeroMQ's buffers are then at their working size).
  const uint64_t warm = total / 20;
  const auto deadline = give_up;
  while (received.load() < warm && std::chrono::steady_clock::now() < deadline &&
         daemon->process().Running())
    std::this_thread::sleep_for(20ms);
  const Memory start = ReadMemory(pid);
  const uint64_t at_start = received.load();

  for (auto& p : producers) p.join();
  auto all_ended = [&] {
    std::lock_guard lock(mu);
    for (const auto& t : tallies)
      if (!t.ended) return false;
    return true;
  };
  while (!all_ended() && std::chrono::steady_clock::now() < deadline && daemon->process().Running())
    std::this_thread::sleep_for(20ms);
  const auto t1 = std::chrono::steady_clock::now();
  const Memory end = ReadMemory(pid);
  stop = true;
  reader.join();

  // mendd's own account: frames in = frames out, nothing rejected.
  auto control = client::ControlClient::Connect(daemon->control());
  ASSERT_TRUE(control.ok());
  auto status = control->Status("");
  ASSERT_TRUE(status.ok()) << status.status().ToString();
  uint64_t solves = 0;
  for (const auto& st : status->streams()) {
    if (st.stream_id().rfind("soak-", 0) != 0) continue;
    EXPECT_EQ(st.frames_in(), per_stream) << st.DebugString();
    EXPECT_EQ(st.frames_out(), per_stream) << st.DebugString();
    EXPECT_EQ(st.rejects_size(), 0) << st.DebugString();
    EXPECT_EQ(st.sequence_gaps(), 0u);
    solves += st.solves();
  }

  EXPECT_EQ(send_failures.load(), 0);
  EXPECT_EQ(subscriber_errors.load(), 0u);
  uint64_t out = 0;
  for (int s = 0; s < kStreams; ++s) {
    const StreamTally& t = tallies[size_t(s)];
    out += t.frames;
    EXPECT_TRUE(t.ended) << "stream " << s;
    EXPECT_EQ(t.frames, per_stream) << "stream " << s;
    EXPECT_EQ(t.ended_published, per_stream) << "stream " << s;
    EXPECT_EQ(t.out_of_order, 0u) << "stream " << s << ": " << t.first_problem;
    EXPECT_EQ(t.wrong_values, 0u) << "stream " << s << ": " << t.first_problem;
  }
  const double seconds = std::chrono::duration<double>(t1 - t0).count();
  std::printf("SOAK frames=%llu streams=%d markers=%d seconds=%.1f frames_per_s=%.0f "
              "rss_start_kib=%lld (after %llu frames) rss_end_kib=%lld hwm_kib=%lld "
              "growth_kib=%lld solves=%llu lookahead_ms=0 window=default\n",
              static_cast<unsigned long long>(out), kStreams, markers, seconds,
              seconds > 0 ? double(out) / seconds : 0.0, static_cast<long long>(start.rss_kib),
              static_cast<unsigned long long>(at_start), static_cast<long long>(end.rss_kib),
              static_cast<long long>(end.hwm_kib),
              static_cast<long long>(end.rss_kib - start.rss_kib),
              static_cast<unsigned long long>(solves));
  ::testing::Test::RecordProperty("soak_frames", std::to_string(out));
  ::testing::Test::RecordProperty("soak_rss_start_kib", std::to_string(start.rss_kib));
  ::testing::Test::RecordProperty("soak_rss_end_kib", std::to_string(end.rss_kib));
  ::testing::Test::RecordProperty("soak_hwm_kib", std::to_string(end.hwm_kib));
  EXPECT_EQ(out, total);
  ASSERT_GT(start.rss_kib, 0) << "no /proc/" << pid << "/status";
  EXPECT_LT(end.rss_kib, start.rss_kib + kRssBoundKib)
      << "mendd grew from " << start.rss_kib << " KiB to " << end.rss_kib << " KiB";
  EXPECT_TRUE(daemon->process().Running()) << daemon->Log();
}

// More streams than workers, each sent at full speed with no flow control:
// every stream's queue (--stream-queue, 4096) fills and stays full while the
// two workers run the other streams (a serial queue runs its whole queue per turn,
// which can take longer than --overload-wait-ms). That is a busy daemon, not a
// stuck one: the producers must be held back and nothing rejected
// "overloaded". (Before mendd told the two apart, this lost frames.) Only
// mendd's own counts are checked: no subscriber, so nothing can be lost after
// mendd.
TEST(MenddOverload, EightStreamsAtFullSpeedLoseNothingWhileTheWorkersAreBusy) {
  auto motion = LoadForStreaming(BundledRecording());
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  // 6480 frames per stream: more than its queue holds. Under the sanitizers
  // (every frame several times slower, so a worker's turn is long anyway)
  // 1620 frames per stream against a queue of 1024.
  const int loops = kUnderSanitizer ? 2 : 8;
  const std::string queue = kUnderSanitizer ? "1024" : "4096";
  const uint64_t per_stream = uint64_t(loops) * uint64_t(motion->frame_count());
  // Gaps to fill make the sessions work (and the workers' turns long).
  auto mask = streaming::CutOcclusions(motion->observed, motion->rate_hz,
                                       streaming::OcclusionProtocol::kLong, 7);
  ASSERT_TRUE(mask.ok()) << mask.status().ToString();
  motion->observed = *mask;
  // Under the sanitizers, 2 s before a queue counts as stuck (8 producers and
  // the solves on 2 cores); the default 200 ms otherwise, as users run it.
  std::vector<std::string> flags = {"--log-level", "warn", "--stream-queue", queue};
  if (kUnderSanitizer) flags.insert(flags.end(), {"--overload-wait-ms", "2000"});
  auto daemon = Mendd::Start(flags);
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  std::vector<std::thread> producers;
  std::atomic<int> send_failures{0};
  for (int s = 0; s < kStreams; ++s) {
    producers.emplace_back([&, s] {
      client::ProducerOptions options;
      options.linger_ms = 60000;
      options.send_timeout_ms = 60000;
      auto producer = client::Producer::Connect(daemon->ingest(), options);
      if (!producer.ok()) {
        ++send_failures;
        return;
      }
      streaming::StreamInfo info;
      info.stream_id = "busy-" + std::to_string(s);
      info.labels = motion->labels;
      info.rate_hz = motion->rate_hz;
      auto sent = producer->SendDescription(info, 1);
      if (!sent.ok() || !sent->has_value()) ++send_failures;
      for (uint64_t seq = 0; seq < per_stream; ++seq) {
        streaming::Frame frame = motion->FrameAt(static_cast<int>(seq % uint64_t(motion->frame_count())));
        for (int m = 0; m < frame.marker_count(); ++m)
          if (!frame.observed[size_t(m)]) frame.position_mm.segment<3>(3 * m).setZero();
        frame.sequence = seq;
        frame.capture_time_ns = static_cast<int64_t>(double(seq) * 1e9 / motion->rate_hz);
        sent = producer->SendFrame(info.stream_id, 1, frame);
        if (!sent.ok() || !sent->has_value()) {
          ++send_failures;
          return;
        }
      }
      sent = producer->SendEnd(info.stream_id, 1, per_stream - 1);
      if (!sent.ok() || !sent->has_value()) ++send_failures;
    });
  }
  for (auto& p : producers) p.join();
  EXPECT_EQ(send_failures.load(), 0);
  auto control = client::ControlClient::Connect(daemon->control());
  ASSERT_TRUE(control.ok());
  // Wait (bounded) until every stream has ended and its last frames have left
  // the publish queue, then check mendd's counts. A stream is "ended" once its
  // queue has flushed the lookahead to the publisher; frames_out counts what
  // the publisher thread has sent, which can trail it by the lookahead's
  // frames (frames_pending says so meanwhile).
  mend::v1::StatusReply reply;
  for (int i = 0; i < 1200; ++i) {
    auto status = control->Status("");
    ASSERT_TRUE(status.ok()) << status.status().ToString();
    reply = *status;
    int ended = 0;
    for (const auto& st : reply.streams())
      if (st.stream_id().rfind("busy-", 0) == 0 && st.state() == "ended" &&
          st.frames_pending() == 0)
        ++ended;
    if (ended == kStreams) break;
    std::this_thread::sleep_for(100ms);
  }
  int streams = 0;
  for (const auto& st : reply.streams()) {
    if (st.stream_id().rfind("busy-", 0) != 0) continue;
    ++streams;
    EXPECT_EQ(st.state(), "ended") << st.DebugString();
    EXPECT_EQ(st.frames_in(), per_stream) << st.DebugString();
    EXPECT_EQ(st.frames_out(), per_stream) << st.DebugString();
    EXPECT_EQ(st.rejects_size(), 0) << st.DebugString();
  }
  EXPECT_EQ(streams, kStreams);
}

}  // namespace
}  // namespace mend::integration
