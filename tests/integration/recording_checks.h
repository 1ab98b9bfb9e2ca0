// Shared checks of the integration tests: the subscriber handshake, sending a
// recording through a real producer, and "every frame exactly once, in order,
// observed values bit for bit".
#ifndef MEND_TESTS_INTEGRATION_RECORDING_CHECKS_H_
#define MEND_TESTS_INTEGRATION_RECORDING_CHECKS_H_

#include <gtest/gtest.h>

#include <chrono>
#include <string>
#include <vector>

#include "client/control_client.h"
#include "client/producer.h"
#include "mendd_process.h"
#include "stream_collector.h"
#include "streaming/motion.h"

namespace mend::integration {

using namespace std::chrono_literals;

// Makes sure the collector's subscription reached mendd (PUB/SUB drops what
// is published before): starts throwaway streams until one is seen.
inline void Handshake(StreamCollector& collector, const std::string& ingest) {
  auto producer = client::Producer::Connect(ingest);
  ASSERT_TRUE(producer.ok());
  streaming::StreamInfo probe;
  probe.labels = {"a"};
  probe.rate_hz = 100;
  for (int i = 0; i < 200; ++i) {
    probe.stream_id = "probe-" + std::to_string(i);
    ASSERT_TRUE(producer->SendDescription(probe, 1).ok());
    if (collector.WaitFor([](const auto& s) {
          for (const auto& [id, st] : s)
            if (id.rfind("probe-", 0) == 0 && st.descriptions > 0) return true;
          return false;
        }, 50ms))
      return;
  }
  FAIL() << "the subscriber never saw mendd's messages";
}

// Sends `motion` as stream `id` at full speed (blocking sends: as fast as
// mendd takes them), with an end of stream.
inline void SendRecording(const std::string& ingest, const std::string& id, const streaming::Motion& motion,
                   uint64_t epoch) {
  client::ProducerOptions options;
  options.linger_ms = 30000;
  options.send_timeout_ms = 30000;
  auto producer = client::Producer::Connect(ingest, options);
  ASSERT_TRUE(producer.ok());
  streaming::StreamInfo info;
  info.stream_id = id;
  info.labels = motion.labels;
  info.rate_hz = motion.rate_hz;
  auto r = producer->SendDescription(info, epoch);
  ASSERT_TRUE(r.ok() && r->has_value());
  for (int f = 0; f < motion.frame_count(); ++f) {
    auto s = producer->SendFrame(id, epoch, motion.FrameAt(f));
    ASSERT_TRUE(s.ok() && s->has_value()) << "frame " << f;
  }
  r = producer->SendEnd(id, epoch, static_cast<uint64_t>(motion.frame_count() - 1));
  ASSERT_TRUE(r.ok() && r->has_value());
}

// Every frame exactly once, in order, observed values bit for bit (the file's
// float32 values), missing ones never reported observed.
inline void ExpectComplete(const CollectedStream& s, const streaming::Motion& motion, uint64_t epoch,
                    const std::string& what) {
  std::vector<const CollectedFrame*> frames;
  for (const auto& f : s.frames)
    if (f.epoch == epoch) frames.push_back(&f);
  ASSERT_EQ(frames.size(), size_t(motion.frame_count())) << what;
  for (int f = 0; f < motion.frame_count(); ++f) {
    const CollectedFrame& c = *frames[size_t(f)];
    ASSERT_EQ(c.sequence, uint64_t(f)) << what;
    ASSERT_EQ(c.state.size(), size_t(motion.marker_count())) << what;
    for (int m = 0; m < motion.marker_count(); ++m) {
      if (motion.observed(f, m)) {
        ASSERT_EQ(c.state[size_t(m)], streaming::MarkerState::kObserved) << what << " frame " << f;
        for (int k = 0; k < 3; ++k)
          ASSERT_EQ(c.position_mm[size_t(3 * m + k)],
                    static_cast<float>(motion.position_mm(f, 3 * m + k)))
              << what << " frame " << f << " marker " << m;
      } else {
        ASSERT_NE(c.state[size_t(m)], streaming::MarkerState::kObserved) << what << " frame " << f;
      }
    }
  }
  bool ended = false;
  for (const auto& e : s.ends)
    if (e.epoch == epoch && e.reason == "end of stream") {
      ended = true;
      EXPECT_EQ(e.frames_published, uint64_t(motion.frame_count())) << what;
    }
  EXPECT_TRUE(ended) << what;
}

inline mend::v1::StreamStats StatsOf(const Mendd& daemon, const std::string& id) {
  auto control = client::ControlClient::Connect(daemon.control());
  EXPECT_TRUE(control.ok());
  auto status = control->Status(id);
  EXPECT_TRUE(status.ok()) << status.status().ToString();
  if (!status.ok() || status->streams_size() != 1) return {};
  return status->streams(0);
}

}  // namespace mend::integration

#endif  // MEND_TESTS_INTEGRATION_RECORDING_CHECKS_H_
