// Bad input against a real mendd process: bytes that are not a message,
// messages of another type, frames of unknown streams, wrong marker and
// position counts, NaN/infinite/absurd coordinates, oversized messages, a
// description that changes mid-stream, duplicated/reordered/skipped sequence
// numbers and capture times that go backwards. For each: the cause is counted
// per stream (or globally when no stream owns it) as `mend status` reports it
// over the control socket, a flood of bad messages gives only a few log lines
// (one per --log-interval-ms per cause), and a good stream sent at the same
// time through the same daemon arrives complete, in order and bit for bit.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "client/control_client.h"
#include "client/producer.h"
#include "mendd_process.h"
#include "proto/codec.h"
#include "recording_checks.h"
#include "stream_collector.h"

namespace mend::integration {
namespace {

using namespace std::chrono_literals;
using streaming::Motion;

// Long enough that every test here runs within one interval: a cause is then
// logged once per stream (the bound is computed from the elapsed time anyway).
constexpr int64_t kLogIntervalMs = 60000;
constexpr uint64_t kEpoch = 1;

class BadInput : public ::testing::Test {
 protected:
  void Start(std::vector<std::string> extra = {}) {
    extra.insert(extra.end(), {"--log-level", "warn", "--log-interval-ms",
                               std::to_string(kLogIntervalMs)});
    auto daemon = Mendd::Start(extra);
    ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
    daemon_ = std::move(*daemon);
    started_ = std::chrono::steady_clock::now();
    collector_ = std::make_unique<StreamCollector>(daemon_.publish());
    ASSERT_TRUE(collector_->ok());
    Handshake(*collector_, daemon_.ingest());
    auto motion = LoadForStreaming(BundledRecording());
    ASSERT_TRUE(motion.ok()) << motion.status().ToString();
    motion_ = std::move(*motion);
    client::ProducerOptions options;
    options.linger_ms = 30000;
    options.send_timeout_ms = 30000;
    auto bad = client::Producer::Connect(daemon_.ingest(), options);
    ASSERT_TRUE(bad.ok());
    bad_ = std::make_unique<client::Producer>(std::move(*bad));
  }

  // The description of stream "bad": the recording's 41 markers.
  void DescribeBad() {
    streaming::StreamInfo info;
    info.stream_id = "bad";
    info.labels = motion_.labels;
    info.rate_hz = motion_.rate_hz;
    auto r = bad_->SendDescription(info, kEpoch);
    ASSERT_TRUE(r.ok() && r->has_value());
  }
  void SendRaw(const std::string& bytes) {
    auto r = bad_->SendRaw(bytes.data(), bytes.size());
    ASSERT_TRUE(r.ok() && r->has_value()) << (r.ok() ? "would block" : r.status().ToString());
  }
  void SendMessage(const mend::v1::IngestMessage& m) { SendRaw(m.SerializeAsString()); }
  void SendBadFrame(const streaming::Frame& frame) {
    auto r = bad_->SendFrame("bad", kEpoch, frame);
    ASSERT_TRUE(r.ok() && r->has_value());
  }
  void EndBad(uint64_t last) {
    auto r = bad_->SendEnd("bad", kEpoch, last);
    ASSERT_TRUE(r.ok() && r->has_value());
  }

  // Runs `bad` while stream "good" (the recording, full speed, its own
  // connection) goes through the daemon; then checks "good" arrived complete,
  // in order, bit for bit, with nothing counted against it.
  void AlongsideGoodStream(const std::function<void()>& bad) {
    std::thread good([&] { SendRecording(daemon_.ingest(), "good", motion_, kEpoch); });
    bad();
    good.join();
    ASSERT_TRUE(collector_->WaitForEnd("good", 120s));
    ExpectComplete(collector_->Snapshot()["good"], motion_, kEpoch, "good");
    const auto stats = StatsOf(daemon_, "good");
    EXPECT_EQ(stats.frames_in(), uint64_t(motion_.frame_count()));
    EXPECT_EQ(stats.frames_out(), uint64_t(motion_.frame_count()));
    EXPECT_EQ(stats.rejects_size(), 0) << stats.DebugString();
    EXPECT_EQ(stats.invalid_values(), 0u);
    EXPECT_EQ(stats.sequence_gaps(), 0u);
    EXPECT_EQ(collector_->errors(), 0u);
  }

  mend::v1::StatusReply Status() {
    auto control = client::ControlClient::Connect(daemon_.control());
    EXPECT_TRUE(control.ok());
    auto status = control->Status("");
    EXPECT_TRUE(status.ok()) << status.status().ToString();
    return status.ok() ? *status : mend::v1::StatusReply{};
  }
  static uint64_t Count(const google::protobuf::RepeatedPtrField<mend::v1::RejectCount>& rejects,
                        const std::string& cause) {
    for (const auto& r : rejects)
      if (r.cause() == cause) return r.count();
    return 0;
  }
  // Rejects of `cause` for stream `id` ("" = the global ones).
  uint64_t Rejects(const std::string& id, const std::string& cause) {
    const auto reply = Status();
    if (id.empty()) return Count(reply.rejects(), cause);
    for (const auto& s : reply.streams())
      if (s.stream_id() == id) return Count(s.rejects(), cause);
    return 0;
  }
  // Counting happens on the daemon's threads: waits (bounded) until `read()`
  // reaches `expected`, then returns the last value read, for an exact check.
  static uint64_t Eventually(const std::function<uint64_t()>& read, uint64_t expected) {
    uint64_t got = read();
    for (int i = 0; i < 1200 && got < expected; ++i) {  // up to 60 s, as the other waits
      std::this_thread::sleep_for(50ms);
      got = read();
    }
    return got;
  }
  void ExpectRejects(const std::string& id, const std::string& cause, uint64_t expected) {
    const uint64_t got = Eventually([&] { return Rejects(id, cause); }, expected);
    EXPECT_EQ(got, expected) << "cause " << cause << " of '" << id << "'; status "
                             << Status().DebugString();
    std::printf("BADINPUT stream=%s cause=%s count=%llu\n", id.empty() ? "(global)" : id.c_str(),
                cause.c_str(), static_cast<unsigned long long>(got));
  }

  // The log mentions `needle` at least once and at most once per log interval.
  void ExpectLoggedOncePerInterval(const std::string& needle) {
    const std::string log = daemon_.Log();
    size_t lines = 0;
    for (size_t at = log.find(needle); at != std::string::npos; at = log.find(needle, at + 1)) ++lines;
    const auto elapsed_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                                std::chrono::steady_clock::now() - started_)
                                .count();
    const size_t bound = 1 + static_cast<size_t>(elapsed_ms / kLogIntervalMs);
    EXPECT_GE(lines, 1u) << needle << " never logged:\n" << log;
    EXPECT_LE(lines, bound) << needle << " logged " << lines << " times:\n" << log;
    std::printf("BADINPUT log '%s' lines=%zu\n", needle.c_str(), lines);
  }

  mend::v1::IngestMessage WireFrame(const std::string& id, int f) const {
    mend::v1::IngestMessage m;
    auto* w = m.mutable_frame();
    w->set_stream_id(id);
    w->set_epoch(kEpoch);
    w->set_sequence(static_cast<uint64_t>(f));
    for (int k = 0; k < motion_.marker_count(); ++k) {
      w->add_observed(true);
      for (int c = 0; c < 3; ++c)
        w->add_position_mm(static_cast<float>(motion_.position_mm(f, 3 * k + c)));
    }
    return m;
  }

  // Every frame of `frames` (indexes into the recording, in the order they
  // must come out) exactly once, observed values bit for bit; markers of
  // `expect` that are missing never reported observed.
  void ExpectFrames(const std::string& id, const Motion& expect, const std::vector<int>& frames) {
    const auto s = collector_->Snapshot()[id];
    ASSERT_EQ(s.frames.size(), frames.size()) << id;
    for (size_t i = 0; i < frames.size(); ++i) {
      const int f = frames[i];
      const CollectedFrame& c = s.frames[i];
      ASSERT_EQ(c.sequence, uint64_t(f)) << id << " at " << i;
      for (int m = 0; m < expect.marker_count(); ++m) {
        if (!expect.observed(f, m)) {
          ASSERT_NE(c.state[size_t(m)], streaming::MarkerState::kObserved) << id << " frame " << f;
          continue;
        }
        ASSERT_EQ(c.state[size_t(m)], streaming::MarkerState::kObserved) << id << " frame " << f;
        for (int k = 0; k < 3; ++k)
          ASSERT_EQ(c.position_mm[size_t(3 * m + k)],
                    static_cast<float>(expect.position_mm(f, 3 * m + k)))
              << id << " frame " << f << " marker " << m;
      }
    }
  }

  std::vector<int> AllFrames() const {
    std::vector<int> all(static_cast<size_t>(motion_.frame_count()));
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    return all;
  }

  Mendd daemon_;
  std::unique_ptr<StreamCollector> collector_;
  std::unique_ptr<client::Producer> bad_;
  Motion motion_;
  std::chrono::steady_clock::time_point started_;
};

TEST_F(BadInput, BytesThatAreNotAMessageAreCountedMalformed) {
  Start();
  AlongsideGoodStream([&] {
    for (int i = 0; i < 1000; ++i) {
      // Field number 0 never parses; then text of varying length.
      std::string bytes = "\x07not a message " + std::to_string(i);
      SendRaw(bytes);
    }
  });
  ExpectRejects("", "malformed", 1000);
  ExpectLoggedOncePerInterval("ingest: rejected (malformed)");
  EXPECT_GE(Status().messages_in(), 1000u + 812u);
}

// libprotobuf itself complains (on stderr, one line per message) about a
// string field that is not UTF-8; mendd routes that through its own log at
// most once per interval, and the message is counted malformed.
TEST_F(BadInput, StringsThatAreNotUtf8AreCountedAndLoggedOncePerInterval) {
  Start();
  AlongsideGoodStream([&] {
    for (int i = 0; i < 1000; ++i) {
      mend::v1::IngestMessage m = WireFrame("good", 0);
      m.mutable_frame()->set_stream_id(std::string("\xff\xfe bad ") + std::to_string(i));
      SendMessage(m);
    }
  });
  ExpectRejects("", "malformed", 1000);
  ExpectLoggedOncePerInterval("invalid UTF-8");
}

// Protobuf carries no type tag: other mend.v1 messages parse as an
// IngestMessage when field numbers line up; the rule checks catch them
// (proto/codec.h). The cause counted is the one the codec gives the bytes.
TEST_F(BadInput, ProtobufOfAnotherTypeIsRejectedByTheRules) {
  Start();
  mend::v1::ControlRequest status;
  status.mutable_status()->set_stream_id("bad");  // reads as a description without labels
  mend::v1::ControlRequest reset;
  reset.mutable_reset()->set_stream_id("bad");  // reads as a frame without markers
  std::string repaired;  // a PublishMessage carrying a RepairedFrame of "bad"
  {
    streaming::RepairedFrame r;
    r.input = motion_.FrameAt(0);
    r.position_mm = r.input.position_mm;
    r.state.assign(size_t(motion_.marker_count()), streaming::MarkerState::kObserved);
    r.error_mm = Eigen::VectorXf::Zero(motion_.marker_count());
    ASSERT_TRUE(proto::EncodeRepaired("bad", kEpoch, r, 0, {}, &repaired).ok());
  }
  const std::vector<std::string> kinds = {status.SerializeAsString(), reset.SerializeAsString(),
                                          repaired};
  std::vector<std::string> causes;
  for (const auto& bytes : kinds) {
    std::string_view cause;
    ASSERT_FALSE(proto::DecodeIngest(bytes.data(), bytes.size(), {}, &cause).ok());
    causes.emplace_back(cause);
  }
  EXPECT_EQ(causes[0], "no_labels");
  EXPECT_EQ(causes[1], "observed_count");
  DescribeBad();
  AlongsideGoodStream([&] {
    for (int i = 0; i < 300; ++i)
      for (const auto& bytes : kinds) SendRaw(bytes);
  });
  // Bytes that name a known stream are counted for it; bytes that do not
  // parse belong to no stream.
  ExpectRejects("bad", causes[0], 300);
  ExpectRejects("bad", causes[1], 300);
  ExpectRejects(causes[2] == "malformed" ? "" : "bad", causes[2], 300);
  ExpectLoggedOncePerInterval("stream 'bad': rejected (" + causes[0] + ")");
  ExpectLoggedOncePerInterval("stream 'bad': rejected (" + causes[1] + ")");
}

TEST_F(BadInput, FramesOfAnUnknownStreamAreCountedGlobally) {
  Start();
  AlongsideGoodStream([&] {
    for (int i = 0; i < 1000; ++i) SendMessage(WireFrame("ghost", i % motion_.frame_count()));
    mend::v1::IngestMessage end;
    end.mutable_end()->set_stream_id("ghost");
    SendMessage(end);
  });
  ExpectRejects("", "unknown_stream", 1001);
  ExpectLoggedOncePerInterval("ingest: rejected (unknown_stream)");
  const auto reply = Status();
  for (const auto& s : reply.streams()) EXPECT_NE(s.stream_id(), "ghost");
}

// Frames whose marker count disagrees with the stream's description, and
// frames whose position count disagrees with their own observed count, are
// rejected and counted for the stream; the stream's good frames in between
// are all published.
TEST_F(BadInput, FramesWithWrongMarkerOrPositionCountsAreRejectedForTheirStream) {
  Start();
  DescribeBad();
  AlongsideGoodStream([&] {
    for (int f = 0; f < motion_.frame_count(); ++f) {
      streaming::Frame frame = motion_.FrameAt(f);
      if (f < 500) {
        streaming::Frame fewer = frame;  // 40 markers for a 41-marker stream
        fewer.observed.pop_back();
        fewer.position_mm.conservativeResize(3 * 40);
        SendBadFrame(fewer);
        mend::v1::IngestMessage short_positions = WireFrame("bad", f);  // 41 observed, 40 x 3 values
        for (int k = 0; k < 3; ++k) short_positions.mutable_frame()->mutable_position_mm()->RemoveLast();
        SendMessage(short_positions);
      }
      SendBadFrame(frame);
    }
    EndBad(uint64_t(motion_.frame_count() - 1));
  });
  ExpectRejects("bad", "marker_count", 500);
  ExpectRejects("bad", "position_count", 500);
  ASSERT_TRUE(collector_->WaitForEnd("bad", 60s));
  ExpectFrames("bad", motion_, AllFrames());
  ExpectLoggedOncePerInterval("stream 'bad': rejected (marker_count)");
  ExpectLoggedOncePerInterval("stream 'bad': rejected (position_count)");
}

// NaN, infinite and absurd coordinates of observed markers are treated as
// missing (filled like any gap) and counted; the frame is still published
// and its other observed values are unchanged.
TEST_F(BadInput, NonFiniteAndAbsurdCoordinatesBecomeMissingAndAreCounted) {
  Start();
  DescribeBad();
  Motion expect = motion_;
  uint64_t spoiled = 0;
  const float kValues[] = {std::numeric_limits<float>::quiet_NaN(),
                           std::numeric_limits<float>::infinity(),
                           -std::numeric_limits<float>::infinity(), 1e30f, -5e6f};
  AlongsideGoodStream([&] {
    for (int f = 0; f < motion_.frame_count(); ++f) {
      streaming::Frame frame = motion_.FrameAt(f);
      // Two markers per frame, one coordinate each.
      for (int j = 0; j < 2; ++j) {
        const int m = (7 * f + 13 * j) % motion_.marker_count();
        if (!frame.observed[size_t(m)]) continue;
        frame.position_mm[3 * m + (f + j) % 3] = kValues[(f + j) % 5];
        expect.observed(f, m) = false;
        ++spoiled;
      }
      SendBadFrame(frame);
    }
    EndBad(uint64_t(motion_.frame_count() - 1));
  });
  ASSERT_GE(spoiled, 1000u);
  ASSERT_TRUE(collector_->WaitForEnd("bad", 60s));
  ExpectFrames("bad", expect, AllFrames());
  const uint64_t invalid = Eventually(
      [&] {
        const auto reply = Status();
        for (const auto& s : reply.streams())
          if (s.stream_id() == "bad") return s.invalid_values();
        return uint64_t{0};
      },
      spoiled);
  EXPECT_EQ(invalid, spoiled);
  std::printf("BADINPUT stream=bad cause=invalid_values count=%llu\n",
              static_cast<unsigned long long>(invalid));
  const auto stats = StatsOf(daemon_, "bad");
  EXPECT_EQ(stats.frames_out(), uint64_t(motion_.frame_count()));
  EXPECT_EQ(stats.rejects_size(), 0) << stats.DebugString();
  ExpectLoggedOncePerInterval("(invalid_values)");
}

// A message beyond --max-message-bytes never reaches the decoder: ZeroMQ
// (ZMQ_MAXMSGSIZE) drops the sender's connection, the sender reconnects by
// itself and its later messages are served. ZeroMQ reports such a drop only as
// a disconnect, so mendd cannot count it; a message under the socket limit but
// beyond the decoder's limits (here: more markers than IngestLimits allows) is
// counted "oversized".
TEST_F(BadInput, OversizedMessagesAreRefusedAndTheSenderRecovers) {
  Start({"--max-message-bytes", "65536"});
  // The oversized messages go on a connection of their own: ZeroMQ drops it,
  // and whatever was in flight behind them with it.
  client::ProducerOptions options;
  options.linger_ms = 0;
  auto big_sender = client::Producer::Connect(daemon_.ingest(), options);
  ASSERT_TRUE(big_sender.ok());
  AlongsideGoodStream([&] {
    const std::string big(100 * 1024, '\x07');
    for (int i = 0; i < 5; ++i) {
      auto r = big_sender->SendRaw(big.data(), big.size());
      ASSERT_TRUE(r.ok() && r->has_value());
      std::this_thread::sleep_for(150ms);  // past the reconnect interval (100 ms)
    }
    mend::v1::IngestMessage many;  // 5000 labels (the limit is 4096), ~40 KB
    many.mutable_description()->set_stream_id("many");
    many.mutable_description()->set_rate_hz(120);
    for (int k = 0; k < 5000; ++k) many.mutable_description()->add_labels("M" + std::to_string(k));
    ASSERT_LT(many.ByteSizeLong(), 65536u);
    for (int i = 0; i < 200; ++i) SendMessage(many);
  });
  ExpectRejects("", "oversized", 200);
  ExpectLoggedOncePerInterval("ingest: rejected (oversized)");
  EXPECT_EQ(Rejects("", "malformed"), 0u);  // the 100 KiB messages were never decoded
  // The sender of the oversized messages is served again (its first messages
  // after a drop may be lost with the connection: repeat until one arrives).
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  bool served = false;
  streaming::StreamInfo info;
  info.stream_id = "after-drop";
  info.labels = motion_.labels;
  info.rate_hz = motion_.rate_hz;
  while (!served && std::chrono::steady_clock::now() < deadline) {
    auto r = big_sender->SendDescription(info, kEpoch, client::SendMode::kDontWait);
    ASSERT_TRUE(r.ok());
    std::this_thread::sleep_for(100ms);
    const auto reply = Status();
    for (const auto& s : reply.streams()) served = served || s.stream_id() == "after-drop";
  }
  EXPECT_TRUE(served) << daemon_.Log();
  EXPECT_TRUE(daemon_.process().Running());
}

// A description whose session would not fit in --max-memory-mb (4000
// markers: about 610 MiB of window and pair statistics) is refused each time it
// comes, and its frames with it; the daemon allocates nothing for it, and the
// stream that fits goes on untouched. Its 1000 frames (130 KB queued each)
// pass through the 256 KiB a stream without a session may queue, a frame or
// two at a time, each counted, none lost as `overloaded`.
TEST_F(BadInput, DescriptionsBeyondTheMemoryBudgetAreRefusedAndCounted) {
  Start({"--max-memory-mb", "64"});
  streaming::StreamInfo huge;
  huge.stream_id = "huge";
  huge.rate_hz = 120;
  for (int k = 0; k < 4000; ++k) huge.labels.push_back("M" + std::to_string(k));
  streaming::Frame frame;
  frame.position_mm = Eigen::VectorXd::Constant(3 * 4000, 100.0);
  frame.observed.assign(4000, 1);
  AlongsideGoodStream([&] {
    for (int i = 0; i < 200; ++i) {
      ASSERT_TRUE(bad_->SendDescription(huge, kEpoch).ok());
      for (int j = 0; j < 5; ++j) {
        frame.sequence = static_cast<uint64_t>(5 * i + j);
        ASSERT_TRUE(bad_->SendFrame("huge", kEpoch, frame).ok());
      }
    }
  });
  ExpectRejects("huge", "memory_budget", 200);
  ExpectRejects("huge", "unknown_stream", 1000);
  ExpectRejects("huge", "overloaded", 0);
  ExpectLoggedOncePerInterval("stream 'huge': rejected (memory_budget)");
  const auto reply = Status();
  EXPECT_EQ(reply.memory_budget_bytes(), uint64_t{64} << 20);
  for (const auto& s : reply.streams()) {
    if (s.stream_id() == "huge") {
      EXPECT_EQ(s.memory_bytes(), 0u);
    }
  }
  EXPECT_TRUE(daemon_.process().Running());
}

// A description that changes the markers or the rate within an epoch is
// rejected; the stream goes on with its first description.
TEST_F(BadInput, DescriptionChangingMidStreamIsRejectedAndTheStreamGoesOn) {
  Start();
  DescribeBad();
  streaming::StreamInfo fewer;
  fewer.stream_id = "bad";
  fewer.labels.assign(motion_.labels.begin(), motion_.labels.end() - 1);
  fewer.rate_hz = motion_.rate_hz;
  streaming::StreamInfo faster;
  faster.stream_id = "bad";
  faster.labels = motion_.labels;
  faster.rate_hz = 2 * motion_.rate_hz;
  AlongsideGoodStream([&] {
    for (int f = 0; f < motion_.frame_count(); ++f) {
      if (f >= 10 && f < 510) {
        ASSERT_TRUE(bad_->SendDescription(fewer, kEpoch).ok());
        ASSERT_TRUE(bad_->SendDescription(faster, kEpoch).ok());
      }
      SendBadFrame(motion_.FrameAt(f));
    }
    EndBad(uint64_t(motion_.frame_count() - 1));
  });
  ExpectRejects("bad", "description_changed", 1000);
  ASSERT_TRUE(collector_->WaitForEnd("bad", 60s));
  ExpectFrames("bad", motion_, AllFrames());
  EXPECT_EQ(collector_->Snapshot()["bad"].descriptions, 1);
  ExpectLoggedOncePerInterval("stream 'bad': rejected (description_changed)");
}

// Duplicates are rejected, a reordered pair is put back in order, skipped
// numbers become a counted gap, and a skipped frame arriving after its gap was
// declared is rejected "too_late". Everything else comes out once, in order.
TEST_F(BadInput, DuplicatedReorderedAndSkippedSequenceNumbers) {
  Start();  // --reorder-frames 4 (default)
  DescribeBad();
  std::vector<int> expected;
  AlongsideGoodStream([&] {
    for (int f = 0; f < motion_.frame_count(); ++f) {
      if (f >= 750 && f <= 752) continue;  // skipped
      if (f >= 700 && f < 720) {           // pairs swapped: 701 700 703 702 ...
        if (f % 2 == 0) {
          SendBadFrame(motion_.FrameAt(f + 1));
          SendBadFrame(motion_.FrameAt(f));
        }
        continue;
      }
      SendBadFrame(motion_.FrameAt(f));
      if (f == 760) SendBadFrame(motion_.FrameAt(751));  // its gap was declared at 757
      if (f >= 1 && f <= 500) {                          // 1000 duplicates
        SendBadFrame(motion_.FrameAt(f - 1));
        SendBadFrame(motion_.FrameAt(f));
      }
    }
    EndBad(uint64_t(motion_.frame_count() - 1));
  });
  for (int f = 0; f < motion_.frame_count(); ++f)
    if (f < 750 || f > 752) expected.push_back(f);
  ExpectRejects("bad", "duplicate", 1000);
  ExpectRejects("bad", "too_late", 1);
  ASSERT_TRUE(collector_->WaitForEnd("bad", 60s));
  ExpectFrames("bad", motion_, expected);
  const auto stats = StatsOf(daemon_, "bad");
  EXPECT_EQ(stats.sequence_gaps(), 3u);
  EXPECT_EQ(stats.frames_in(), uint64_t(expected.size()));
  EXPECT_EQ(stats.frames_out(), uint64_t(expected.size()));
  std::printf("BADINPUT stream=bad cause=sequence_gaps count=%llu\n",
              static_cast<unsigned long long>(stats.sequence_gaps()));
  const auto ends = collector_->Snapshot()["bad"].ends;
  for (const auto& e : ends) {
    if (e.reason == "end of stream") {
      EXPECT_EQ(e.frames_published, uint64_t(expected.size()));
    }
  }
  ExpectLoggedOncePerInterval("stream 'bad': rejected (duplicate)");
  ExpectLoggedOncePerInterval("stream 'bad': rejected (too_late)");
}

// Capture times that jump backwards are a notice, not a reject of the frame:
// counted "time_backwards", every frame still published in sequence order.
TEST_F(BadInput, CaptureTimesJumpingBackwardsAreCountedAndFramesPublished) {
  Start();
  DescribeBad();
  uint64_t backwards = 0;
  AlongsideGoodStream([&] {
    for (int f = 0; f < motion_.frame_count(); ++f) {
      streaming::Frame frame = motion_.FrameAt(f);
      if (f % 2 == 1) {
        frame.capture_time_ns -= 1'000'000'000;  // 1 s before the previous frame
        ++backwards;
      }
      SendBadFrame(frame);
    }
    EndBad(uint64_t(motion_.frame_count() - 1));
  });
  ExpectRejects("bad", "time_backwards", backwards);
  ASSERT_TRUE(collector_->WaitForEnd("bad", 60s));
  ExpectFrames("bad", motion_, AllFrames());
  EXPECT_EQ(StatsOf(daemon_, "bad").frames_out(), uint64_t(motion_.frame_count()));
  ExpectLoggedOncePerInterval("stream 'bad': rejected (time_backwards)");
}

}  // namespace
}  // namespace mend::integration
