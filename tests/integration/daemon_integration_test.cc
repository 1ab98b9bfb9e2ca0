// mendd as a real process on loopback, driven by the client library, the
// `mend` tool and the Python subscriber: completeness, ordering, bit-for-bit
// observed values, isolation under faults, drain on SIGTERM, and offline
// fill == replay through the daemon.
#include <signal.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <thread>

#include <zmq.hpp>

#include "client/control_client.h"
#include "client/motion_io.h"
#include "client/producer.h"
#include "mendd_process.h"
#include "recording_checks.h"
#include "stream_collector.h"
#include "streaming/occlusion.h"
#include "tests/under_sanitizer.h"

namespace mend::integration {
namespace {

using namespace std::chrono_literals;
using streaming::Motion;

using mend::testing::kUnderSanitizer;

const char* kRecordings[] = {"85_02.c3d", "HDM_mm_01-02_03_120.c3d", "03_rolling.c3d"};

TEST(MenddIntegration, ReplayOfEachRecordingAtFullSpeedArrivesComplete) {
  auto daemon = Mendd::Start({"--log-level", "warn"});
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  StreamCollector collector(daemon->publish());
  ASSERT_TRUE(collector.ok());
  Handshake(collector, daemon->ingest());
  for (const char* file : kRecordings) {
    auto motion = LoadForStreaming(SharedData(file));
    ASSERT_TRUE(motion.ok()) << motion.status().ToString();
    const std::string id = std::string("one-") + file;
    SendRecording(daemon->ingest(), id, *motion, 11);
    ASSERT_TRUE(collector.WaitForEnd(id, 120s)) << file;
    ExpectComplete(collector.Snapshot()[id], *motion, 11, file);
    const auto stats = StatsOf(*daemon, id);
    EXPECT_EQ(stats.frames_in(), uint64_t(motion->frame_count())) << file;
    EXPECT_EQ(stats.frames_out(), uint64_t(motion->frame_count())) << file;
    EXPECT_EQ(stats.rejects_size(), 0) << file;
    EXPECT_EQ(stats.sequence_gaps(), 0u) << file;
  }
  EXPECT_EQ(collector.errors(), 0u);
}

TEST(MenddIntegration, FourStreamsAtOnceAtFullSpeedArriveComplete) {
  auto daemon = Mendd::Start({"--log-level", "warn"});
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  StreamCollector collector(daemon->publish());
  Handshake(collector, daemon->ingest());
  std::vector<std::pair<std::string, Motion>> streams;
  const char* files[] = {"85_02.c3d", "HDM_mm_01-02_03_120.c3d", "03_rolling.c3d", "85_02.c3d"};
  for (int i = 0; i < 4; ++i) {
    auto motion = LoadForStreaming(SharedData(files[i]));
    ASSERT_TRUE(motion.ok());
    streams.emplace_back("four-" + std::to_string(i), std::move(*motion));
  }
  std::vector<std::thread> producers;
  for (auto& [id, motion] : streams)
    producers.emplace_back([&, id = id] { SendRecording(daemon->ingest(), id, motion, 5); });
  for (auto& t : producers) t.join();
  for (auto& [id, motion] : streams) {
    ASSERT_TRUE(collector.WaitForEnd(id, 120s)) << id;
    ExpectComplete(collector.Snapshot()[id], motion, 5, id);
  }
}

// The `mend` tool end to end: replay a file at full speed, record it, and the
// recording equals the original on every observed marker.
TEST(MenddIntegration, MendReplayAndRecordThroughTheDaemon) {
  auto daemon = Mendd::Start({"--log-level", "warn"});
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  const std::string dir = TempDir("tool");
  const std::string out = dir + "/recorded.c3d", states = dir + "/states.csv";
  auto recorder = Process::Spawn({MEND_TOOL_PATH, "record", "--from", daemon->publish(), "--stream",
                                  "tool", "--out", out, "--states", states, "--timeout-ms", "60000"},
                                 dir + "/record.out", dir + "/record.err");
  ASSERT_TRUE(recorder.ok());
  std::this_thread::sleep_for(kSubscriptionSettle);  // the recorder subscribes
  std::string replay_out;
  auto replay = RunMend({"replay", BundledRecording(), "--to", daemon->ingest(), "--stream", "tool",
                         "--speed", "0"},
                        &replay_out);
  ASSERT_TRUE(replay.ok());
  EXPECT_EQ(*replay, 0) << replay_out;
  auto code = recorder->Wait(60s);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 0) << ReadFile(dir + "/record.err");
  EXPECT_NE(ReadFile(dir + "/record.out").find("recorded 810 frames"), std::string::npos)
      << ReadFile(dir + "/record.out");
  auto original = LoadForStreaming(BundledRecording());
  auto recorded = client::ReadMotion(out);
  ASSERT_TRUE(original.ok() && recorded.ok());
  ASSERT_EQ(recorded->frame_count(), original->frame_count());
  ASSERT_EQ(recorded->labels, original->labels);
  for (int f = 0; f < original->frame_count(); ++f)
    for (int m = 0; m < original->marker_count(); ++m) {
      if (!original->observed(f, m)) continue;
      ASSERT_TRUE(recorded->observed(f, m));
      for (int k = 0; k < 3; ++k)
        ASSERT_EQ(float(recorded->position_mm(f, 3 * m + k)), float(original->position_mm(f, 3 * m + k)));
    }
  // One header line, one line per frame.
  const std::string states_text = ReadFile(states);
  EXPECT_EQ(std::count(states_text.begin(), states_text.end(), '\n'), 811);

  std::string status_out;
  auto status = RunMend({"status", "--control", daemon->control(), "--json"}, &status_out);
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(*status, 0) << status_out;
  EXPECT_NE(status_out.find("\"stream_id\":\"tool\""), std::string::npos) << status_out;
  EXPECT_NE(status_out.find("\"frames_out\":810"), std::string::npos) << status_out;
}

// A producer killed mid-stream (SIGKILL: no end of stream) and restarted (new
// epoch); the other stream is served throughout and arrives complete.
TEST(MenddIntegration, KilledAndRestartedProducerLeavesOtherStreamsServed) {
  // No idle timeout on a loaded machine between the kill and the restart: the
  // epoch must end "new epoch".
  auto daemon = Mendd::Start({"--log-level", "warn", "--idle-timeout-ms", "60000"});
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  StreamCollector collector(daemon->publish());
  Handshake(collector, daemon->ingest());
  auto motion = LoadForStreaming(BundledRecording());
  ASSERT_TRUE(motion.ok());
  const std::string dir = TempDir("kill");
  // The steady stream: paced at 4x real time (about 1.7 s).
  auto steady = Process::Spawn({MEND_TOOL_PATH, "replay", BundledRecording(), "--to", daemon->ingest(),
                                "--stream", "steady", "--speed", "4", "--epoch", "1", "--quiet"},
                               dir + "/steady.out", dir + "/steady.err");
  ASSERT_TRUE(steady.ok());
  auto victim = Process::Spawn({MEND_TOOL_PATH, "replay", BundledRecording(), "--to", daemon->ingest(),
                                "--stream", "victim", "--speed", "4", "--loop", "20", "--epoch", "1",
                                "--quiet"},
                               dir + "/victim1.out", dir + "/victim1.err");
  ASSERT_TRUE(victim.ok());
  ASSERT_TRUE(collector.WaitFor(
      [](const auto& s) { return s.count("victim") && s.at("victim").frames.size() >= 100; }, 30s));
  victim->Signal(SIGKILL);
  ASSERT_TRUE(victim->Wait(10s).ok());
  auto restarted = RunMend({"replay", BundledRecording(), "--to", daemon->ingest(), "--stream",
                            "victim", "--speed", "0", "--epoch", "2", "--quiet"});
  ASSERT_TRUE(restarted.ok());
  EXPECT_EQ(*restarted, 0);
  auto steady_code = steady->Wait(60s);
  ASSERT_TRUE(steady_code.ok());
  EXPECT_EQ(*steady_code, 0);

  ASSERT_TRUE(collector.WaitForEnd("steady", 60s));
  ASSERT_TRUE(collector.WaitForEnd("victim", 60s, "end of stream"));
  auto streams = collector.Snapshot();
  ExpectComplete(streams["steady"], *motion, 1, "steady");
  ExpectComplete(streams["victim"], *motion, 2, "victim after restart");
  // Epoch 1 of the victim: a gap-free prefix, flushed and ended by the restart.
  uint64_t expect = 0;
  for (const auto& f : streams["victim"].frames) {
    if (f.epoch == 1) {
      ASSERT_EQ(f.sequence, expect++);
    }
  }
  EXPECT_GE(expect, 100u);
  bool new_epoch = false;
  for (const auto& e : streams["victim"].ends)
    if (e.epoch == 1 && e.reason == "new epoch") {
      new_epoch = true;
      EXPECT_EQ(e.frames_published, expect);
    }
  EXPECT_TRUE(new_epoch);
}

// A subscriber that connects and never reads: mendd keeps ingesting and
// publishing to everyone else; nothing blocks. (ZeroMQ's PUB drops the stuck
// subscriber's messages once its queue, --publish-hwm plus the kernel's socket
// buffers, is full.)
TEST(MenddIntegration, SubscriberThatStopsReadingDoesNotBlockOthers) {
  // A queue of 5000 per subscriber: the stuck one overflows within the 16,000
  // frames sent, while a reader starved of CPU for ~0.4 s on this loaded
  // 2-core machine still loses nothing.
  auto daemon = Mendd::Start({"--log-level", "warn", "--publish-hwm", "5000"});
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  zmq::context_t context(1);
  zmq::socket_t stuck(context, zmq::socket_type::sub);
  stuck.set(zmq::sockopt::rcvhwm, 10);
  stuck.set(zmq::sockopt::rcvbuf, 4096);
  stuck.set(zmq::sockopt::subscribe, "");
  stuck.connect(daemon->publish());
  StreamCollector collector(daemon->publish());
  Handshake(collector, daemon->ingest());
  auto motion = LoadForStreaming(SharedData("HDM_mm_01-02_03_120.c3d"));
  ASSERT_TRUE(motion.ok());
  int total = 0;
  for (const char* id : {"busy-1", "busy-2", "busy-3", "busy-4"}) {
    SendRecording(daemon->ingest(), id, *motion, 1);
    ASSERT_TRUE(collector.WaitForEnd(id, 60s))
        << "collector has " << collector.Snapshot()[id].frames.size() << " frames; mendd: "
        << StatsOf(*daemon, id).DebugString();
    ExpectComplete(collector.Snapshot()[id], *motion, 1, id);
    EXPECT_EQ(StatsOf(*daemon, id).frames_out(), uint64_t(motion->frame_count()));
    total += motion->frame_count();
  }
  // What the stuck subscriber's queues held; the rest was dropped for it alone.
  zmq::message_t part;
  int got = 0;
  while (stuck.recv(part, zmq::recv_flags::dontwait))
    if (!part.more()) ++got;
  EXPECT_LE(got, total + 20);
  ::testing::Test::RecordProperty("stuck_subscriber_messages", got);
  ::testing::Test::RecordProperty("frames_published", total);
  std::printf("stuck subscriber held %d of %d published frames\n", got, total);
}

// mendd killed (SIGKILL) and started again on the same ports: the producer
// (repeating its description) and the subscriber reconnect by themselves and
// the stream resumes; a new stream is served by the restarted daemon.
TEST(MenddIntegration, DaemonRestartClientsReconnectByThemselves) {
  auto first = Mendd::Start({"--log-level", "warn"});
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  const std::string ingest = first->ingest(), publish = first->publish(), control = first->control();
  StreamCollector collector(publish);
  Handshake(collector, ingest);
  const std::string dir = TempDir("restart");
  // 810 frames x 3 loops at 2x: about 10 s.
  auto replay = Process::Spawn({MEND_TOOL_PATH, "replay", BundledRecording(), "--to", ingest,
                                "--stream", "survivor", "--speed", "2", "--loop", "3",
                                "--describe-every-ms", "200", "--quiet"},
                               dir + "/replay.out", dir + "/replay.err");
  ASSERT_TRUE(replay.ok());
  ASSERT_TRUE(collector.WaitFor(
      [](const auto& s) { return s.count("survivor") && s.at("survivor").frames.size() >= 200; }, 30s));
  first->process().Signal(SIGKILL);
  ASSERT_TRUE(first->process().Wait(10s).ok());
  const size_t before = collector.Snapshot()["survivor"].frames.size();
  std::this_thread::sleep_for(500ms);
  auto second = Mendd::Start({"--log-level", "warn"}, ingest, publish, control);
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  // Frames flow again through the new daemon.
  ASSERT_TRUE(collector.WaitFor(
      [&](const auto& s) { return s.at("survivor").frames.size() >= before + 200; }, 30s))
      << second->Log();
  // And a stream that starts now is served completely.
  auto motion = LoadForStreaming(BundledRecording());
  ASSERT_TRUE(motion.ok());
  SendRecording(ingest, "newcomer", *motion, 1);
  ASSERT_TRUE(collector.WaitForEnd("newcomer", 60s));
  ExpectComplete(collector.Snapshot()["newcomer"], *motion, 1, "newcomer");
  auto code = replay->Wait(60s);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 0) << ReadFile(dir + "/replay.err");
  ASSERT_TRUE(collector.WaitForEnd("survivor", 30s, "end of stream"));
  // After the restart the survivor's frames are in order without repeats.
  const auto s = collector.Snapshot()["survivor"];
  for (size_t i = before + 1; i < s.frames.size(); ++i)
    ASSERT_GT(s.frames[i].sequence, s.frames[i - 1].sequence) << i;
  EXPECT_EQ(s.frames.back().sequence, 3u * 810u - 1u);
}

// SIGTERM publishes the frames held for lookahead, ends the streams
// ("shutdown") and exits 0.
TEST(MenddIntegration, SigtermDrainsHeldFramesAndExitsZero) {
  auto daemon = Mendd::Start({"--log-level", "warn", "--lookahead-ms", "500",  // 60 frames
                              "--idle-timeout-ms", "60000"});  // held until SIGTERM, however slow
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  StreamCollector collector(daemon->publish());
  Handshake(collector, daemon->ingest());
  auto motion = LoadForStreaming(BundledRecording());
  ASSERT_TRUE(motion.ok());
  auto producer = client::Producer::Connect(daemon->ingest());
  ASSERT_TRUE(producer.ok());
  streaming::StreamInfo info;
  info.stream_id = "drain";
  info.labels = motion->labels;
  info.rate_hz = motion->rate_hz;
  ASSERT_TRUE(producer->SendDescription(info, 1).ok());
  for (int f = 0; f < 300; ++f) ASSERT_TRUE(producer->SendFrame("drain", 1, motion->FrameAt(f)).ok());
  ASSERT_TRUE(collector.WaitFor(
      [](const auto& s) { return s.count("drain") && s.at("drain").frames.size() >= 240; }, 30s));
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(collector.Snapshot()["drain"].frames.size(), 240u);  // 60 held
  daemon->process().Signal(SIGTERM);
  auto code = daemon->process().Wait(20s);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 0) << daemon->Log();
  ASSERT_TRUE(collector.WaitForEnd("drain", 10s, "shutdown"));
  const auto s = collector.Snapshot()["drain"];
  ASSERT_EQ(s.frames.size(), 300u);
  for (size_t i = 0; i < s.frames.size(); ++i) EXPECT_EQ(s.frames[i].sequence, i);
}

// `mend fill --method stream` equals replay + record through mendd with the
// same lookahead. Equality needs every background window solve adopted at the
// frame it is due at (session.h: "Determinism"). At --speed 1 they normally
// are, but on a loaded 2-core machine a low-priority solve can come back
// late, so the daemon runs with --late-solves wait (the stream waits for an
// overdue solve instead of adopting it later) and the comparison is exact.
TEST(MenddIntegration, FillByStreamEqualsReplayThroughDaemon) {
  if (kUnderSanitizer)
    GTEST_SKIP() << "under ASan the stream waits seconds for every window solve (minutes in all); "
                    "the equality is checked by the regular build";
  const std::string dir = TempDir("fill");
  auto truth = LoadForStreaming(BundledRecording());
  ASSERT_TRUE(truth.ok());
  Motion occluded = *truth;
  auto mask = streaming::CutOcclusions(truth->observed, truth->rate_hz,
                                       streaming::OcclusionProtocol::kLong, 3);
  ASSERT_TRUE(mask.ok());
  occluded.observed = *mask;
  for (int f = 0; f < occluded.frame_count(); ++f)
    for (int m = 0; m < occluded.marker_count(); ++m)
      if (!occluded.observed(f, m)) occluded.position_mm.block<1, 3>(f, 3 * m).setZero();
  const std::string in = dir + "/occluded.c3d";
  ASSERT_TRUE(client::WriteMotion(in, occluded).ok());

  auto daemon = Mendd::Start({"--log-level", "info", "--lookahead-ms", "100", "--late-solves", "wait"});
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  const std::string recorded_path = dir + "/recorded.c3d", filled_path = dir + "/filled.c3d";
  auto recorder = Process::Spawn({MEND_TOOL_PATH, "record", "--from", daemon->publish(), "--stream",
                                  "fill", "--out", recorded_path, "--timeout-ms", "60000"},
                                 dir + "/record.out", dir + "/record.err");
  ASSERT_TRUE(recorder.ok());
  std::this_thread::sleep_for(kSubscriptionSettle);  // the recorder subscribes
  std::string out;
  auto replay = RunMend({"replay", in, "--to", daemon->ingest(), "--stream", "fill", "--speed", "1"}, &out);
  ASSERT_TRUE(replay.ok());
  ASSERT_EQ(*replay, 0) << out;
  auto code = recorder->Wait(60s);
  ASSERT_TRUE(code.ok());
  ASSERT_EQ(*code, 0) << ReadFile(dir + "/record.err");
  auto fill = RunMend({"fill", in, filled_path, "--method", "stream", "--lookahead-ms", "100"}, &out);
  ASSERT_TRUE(fill.ok());
  ASSERT_EQ(*fill, 0) << out;

  auto recorded = client::ReadMotion(recorded_path);
  auto filled = client::ReadMotion(filled_path);
  ASSERT_TRUE(recorded.ok() && filled.ok());
  ASSERT_EQ(recorded->frame_count(), filled->frame_count());
  ASSERT_EQ(recorded->marker_count(), filled->marker_count());
  int64_t differ = 0;
  double max_diff = 0;
  for (int f = 0; f < filled->frame_count(); ++f)
    for (int m = 0; m < filled->marker_count(); ++m) {
      ASSERT_EQ(recorded->observed(f, m), filled->observed(f, m)) << f << " " << m;
      for (int k = 0; k < 3; ++k) {
        const double d = std::abs(recorded->position_mm(f, 3 * m + k) - filled->position_mm(f, 3 * m + k));
        if (d > 0) ++differ;
        max_diff = std::max(max_diff, d);
      }
    }
  const auto stats = StatsOf(*daemon, "fill");
  EXPECT_EQ(differ, 0) << "max difference " << max_diff << " mm; mendd adopted " << stats.solves()
                       << " solves; log: " << daemon->Log();
  EXPECT_GT((!mask->array()).count(), 0);
  // mendd made fits between frames (--prepare-fits, the default) and its
  // frames took them, and ran emissions dry before frames were due
  // (--warm-lead-us, the default); mend fill did neither, and the outputs
  // are equal.
  EXPECT_GT(stats.prepared_fits_taken(), 0u) << stats.prepared_fits();
  // At gap starts it also fitted for the gap ending on the next frame (the
  // long protocol's gaps went on: those are rarely taken).
  EXPECT_GT(stats.prepared_return_fits(), 0u);
  EXPECT_LE(stats.prepared_return_fits_taken(), stats.prepared_return_fits());
  EXPECT_GT(stats.warms(), 0u);
  // Every frame but the 12 the end released (100 ms at 120 Hz) names the
  // arrival that released it, and the latency beyond the lookahead is
  // reported from those.
  EXPECT_EQ(stats.release_latency().count(), uint64_t(filled->frame_count() - 12));
  EXPECT_EQ(stats.added_latency().count(), uint64_t(filled->frame_count()));
  EXPECT_NE(ReadFile(dir + "/record.out").find("the other 12 released by the end of the stream"),
            std::string::npos)
      << ReadFile(dir + "/record.out");
}

// `mend eval --via` scores what a running mendd publishes: with the same
// lookahead and late solves waited for, every figure equals the in-process
// engine's (the same cuts, the same session); misuse is refused with exit 2.
TEST(MenddIntegration, EvalThroughTheDaemonEqualsEvalInProcess) {
  if (kUnderSanitizer)
    GTEST_SKIP() << "under ASan the stream waits seconds for every window solve; the equality is "
                    "checked by the regular build";
  auto daemon = Mendd::Start({"--log-level", "info", "--lookahead-ms", "250", "--late-solves", "wait"});
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  const std::vector<std::string> common = {"eval", BundledRecording(), "--protocol", "burst", "--seeds", "2",
                                           "--method", "stream", "--baselines", "", "--json"};
  auto without_seconds = [](std::string json) {
    // Drop the run times, the only figures that may differ.
    for (size_t at; (at = json.find("\"seconds\":")) != std::string::npos;) {
      const size_t end = json.find_first_of(",}", at);
      json.erase(at, end - at);
    }
    const size_t results = json.find("\"results\":");
    return results == std::string::npos ? std::string() : json.substr(results);
  };
  std::string via_out, local_out;
  std::vector<std::string> via_args = common;
  for (const char* a : {"--speed", "0", "--via", "", "--subscribe", ""}) via_args.push_back(a);
  via_args[via_args.size() - 3] = daemon->ingest();
  via_args[via_args.size() - 1] = daemon->publish();
  auto via = RunMend(via_args, &via_out);
  ASSERT_TRUE(via.ok());
  ASSERT_EQ(*via, 0) << via_out;
  std::vector<std::string> local_args = common;
  for (const char* a : {"--lookahead-ms", "250"}) local_args.push_back(a);
  auto local = RunMend(local_args, &local_out);
  ASSERT_TRUE(local.ok());
  ASSERT_EQ(*local, 0) << local_out;
  EXPECT_NE(via_out.find("\"via\":\"" + daemon->ingest() + "\""), std::string::npos) << via_out;
  EXPECT_NE(via_out.find("\"mean_mm\":"), std::string::npos) << via_out;
  EXPECT_EQ(without_seconds(via_out), without_seconds(local_out));

  std::string out;
  auto lonely = RunMend({"eval", BundledRecording(), "--via", daemon->ingest()}, &out);
  ASSERT_TRUE(lonely.ok());
  EXPECT_EQ(*lonely, 2) << out;
  EXPECT_NE(out.find("--subscribe"), std::string::npos) << out;
  auto global = RunMend({"eval", BundledRecording(), "--method", "global", "--via", daemon->ingest(), "--subscribe",
                         daemon->publish()},
                        &out);
  ASSERT_TRUE(global.ok());
  EXPECT_EQ(*global, 2) << out;
}

// A subscriber written against the .proto alone (Python) reads a real
// stream: every frame, and the same float32 positions the C++ client sees.
TEST(MenddIntegration, PythonSubscriberReadsARealStream) {
  if (access("/usr/bin/python3", X_OK) != 0) GTEST_SKIP() << "no /usr/bin/python3";
  auto daemon = Mendd::Start({"--log-level", "warn"});
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  const std::string dir = TempDir("python");
  const std::string lines_path = dir + "/python.out";
  auto python = Process::Spawn({"/usr/bin/python3", std::string(MEND_SOURCE_DIR) +
                                                        "/tools/python/mend_subscriber.py",
                                "--endpoint", daemon->publish(), "--stream", "py", "--until-ended",
                                "--ready", "--idle-timeout", "60"},
                               lines_path, dir + "/python.err");
  ASSERT_TRUE(python.ok());
  for (int i = 0; i < 200 && ReadFile(lines_path).find("\"ready\"") == std::string::npos; ++i)
    std::this_thread::sleep_for(50ms);
  ASSERT_NE(ReadFile(lines_path).find("\"ready\""), std::string::npos) << ReadFile(dir + "/python.err");
  StreamCollector collector(daemon->publish(), "py");
  std::this_thread::sleep_for(kSubscriptionSettle);  // both subscriptions reach mendd
  auto motion = LoadForStreaming(BundledRecording());
  ASSERT_TRUE(motion.ok());
  SendRecording(daemon->ingest(), "py", *motion, 1);
  auto code = python->Wait(60s);
  ASSERT_TRUE(code.ok());
  ASSERT_EQ(*code, 0) << ReadFile(dir + "/python.err");
  ASSERT_TRUE(collector.WaitForEnd("py", 10s));
  const auto cpp = collector.Snapshot()["py"];
  ASSERT_EQ(cpp.frames.size(), 810u);

  // FNV-1a 64 of the little-endian float32 positions, as the script computes it.
  auto fnv = [](const std::vector<float>& v) {
    uint64_t h = 0xCBF29CE484222325ull;
    const auto* bytes = reinterpret_cast<const unsigned char*>(v.data());
    for (size_t i = 0; i < v.size() * sizeof(float); ++i) {
      h ^= bytes[i];
      h *= 0x100000001B3ull;
    }
    char buffer[17];
    std::snprintf(buffer, sizeof(buffer), "%016llx", static_cast<unsigned long long>(h));
    return std::string(buffer);
  };
  std::ifstream lines(lines_path);
  std::string line;
  size_t frames = 0;
  while (std::getline(lines, line)) {
    if (line.find("\"event\": \"frame\"") == std::string::npos &&
        line.find("\"event\":\"frame\"") == std::string::npos)
      continue;
    ASSERT_LT(frames, cpp.frames.size());
    const std::string hash = fnv(cpp.frames[frames].position_mm);
    EXPECT_NE(line.find(hash), std::string::npos) << "frame " << frames << ": " << line;
    ++frames;
  }
  EXPECT_EQ(frames, 810u);
}

}  // namespace
}  // namespace mend::integration
