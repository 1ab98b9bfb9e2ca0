// The publisher on a real PUB socket (loopback TCP) read by a real SUB socket:
// whoever sends (a worker inline, or the publisher thread from its queue),
// every message arrives once and each stream's messages keep their order.
#include "server/publisher.h"

#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <variant>
#include <vector>

#include <zmq.hpp>

#include "proto/codec.h"
#include "server/stream_metrics.h"

namespace mend::server {
namespace {

using namespace std::chrono_literals;

constexpr int kMarkers = 4;

OutboundMessage FrameMessage(const std::string& stream, uint64_t sequence,
                             const std::shared_ptr<StreamMetrics>& metrics) {
  OutboundMessage m;
  m.kind = OutboundMessage::Kind::kFrame;
  m.stream_id = stream;
  m.epoch = 1;
  m.metrics = metrics;
  streaming::RepairedFrame& f = m.frame;
  f.input.sequence = sequence;
  f.input.capture_time_ns = int64_t(sequence) * 10'000'000;
  f.input.position_mm = Eigen::VectorXd::Constant(3 * kMarkers, double(sequence));
  f.input.observed.assign(kMarkers, 1);
  f.position_mm = f.input.position_mm;
  f.state.assign(kMarkers, streaming::MarkerState::kObserved);
  f.error_mm = Eigen::VectorXf::Zero(kMarkers);
  return m;
}

class PublisherTest : public ::testing::Test {
 protected:
  void SetUp() override {
    zmq::socket_t pub(context_, zmq::socket_type::pub);
    pub.set(zmq::sockopt::sndhwm, 0);  // nothing dropped in this test
    pub.set(zmq::sockopt::linger, 1000);
    pub.bind("tcp://127.0.0.1:*");
    endpoint_ = pub.get(zmq::sockopt::last_endpoint);
    sub_ = zmq::socket_t(context_, zmq::socket_type::sub);
    sub_.set(zmq::sockopt::rcvhwm, 0);
    sub_.set(zmq::sockopt::subscribe, "");
    sub_.connect(endpoint_);
    publisher_ = std::make_unique<Publisher>(std::move(pub), 1 << 20);
    publisher_->Start();
  }
  void TearDown() override {
    if (publisher_) publisher_->Stop();
  }

  // Sends frames of stream "probe" until one arrives (the subscription takes
  // a moment to reach the PUB socket); drains them.
  void Handshake() {
    auto metrics = std::make_shared<StreamMetrics>("probe");
    for (int attempt = 0; attempt < 100; ++attempt) {
      ASSERT_TRUE(publisher_->Enqueue(FrameMessage("probe", uint64_t(attempt), metrics)));
      zmq::message_t topic;
      sub_.set(zmq::sockopt::rcvtimeo, 50);
      if (sub_.recv(topic)) {
        zmq::message_t body;
        ASSERT_TRUE(sub_.recv(body));
        sub_.set(zmq::sockopt::rcvtimeo, 200);
        while (sub_.recv(topic)) ASSERT_TRUE(sub_.recv(body));
        probes_ = publisher_->messages_sent();
        return;
      }
    }
    FAIL() << "the subscriber never received a probe";
  }

  // Receives `count` messages; per stream, the sequences in arrival order.
  std::map<std::string, std::vector<uint64_t>> Receive(size_t count) {
    std::map<std::string, std::vector<uint64_t>> got;
    sub_.set(zmq::sockopt::rcvtimeo, 10000);
    proto::PublishDecoder decoder;
    for (size_t i = 0; i < count; ++i) {
      zmq::message_t topic, body;
      if (!sub_.recv(topic) || !sub_.recv(body)) {
        ADD_FAILURE() << "received " << i << " of " << count << " messages";
        break;
      }
      proto::Publish message;
      Status decoded = decoder.DecodeInto(body.data(), body.size(), &message);
      EXPECT_TRUE(decoded.ok()) << decoded.ToString();
      const auto* frame = std::get_if<proto::PublishedFrame>(&message);
      if (!frame) {
        ADD_FAILURE() << "message " << i << " is not a frame";
        continue;
      }
      EXPECT_EQ(topic.to_string(), frame->stream_id);
      got[frame->stream_id].push_back(frame->frame.input.sequence);
    }
    return got;
  }

  zmq::context_t context_;
  std::string endpoint_;
  zmq::socket_t sub_;
  std::unique_ptr<Publisher> publisher_;
  uint64_t probes_ = 0;
};

TEST_F(PublisherTest, ConcurrentStreamsEachArriveOnceInOrder) {
  Handshake();
  constexpr int kStreams = 4;
  constexpr int kFrames = 3000;
  std::vector<std::shared_ptr<StreamMetrics>> metrics;
  for (int s = 0; s < kStreams; ++s)
    metrics.push_back(std::make_shared<StreamMetrics>("s" + std::to_string(s)));
  std::vector<std::thread> workers;
  for (int s = 0; s < kStreams; ++s) {
    workers.emplace_back([&, s] {
      const std::string id = "s" + std::to_string(s);
      for (int q = 0; q < kFrames; ++q) {
        EXPECT_TRUE(publisher_->Enqueue(FrameMessage(id, uint64_t(q), metrics[s])));
        if (q % 64 == 0) std::this_thread::yield();
      }
    });
  }
  auto got = Receive(size_t(kStreams) * kFrames);
  for (std::thread& t : workers) t.join();
  ASSERT_EQ(got.size(), size_t(kStreams));
  for (int s = 0; s < kStreams; ++s) {
    const std::vector<uint64_t>& seq = got["s" + std::to_string(s)];
    ASSERT_EQ(seq.size(), size_t(kFrames)) << "stream s" << s;
    for (int q = 0; q < kFrames; ++q) ASSERT_EQ(seq[q], uint64_t(q)) << "stream s" << s;
    EXPECT_EQ(metrics[s]->Snapshot().frames_out, uint64_t(kFrames));
  }
  EXPECT_EQ(publisher_->messages_sent(), probes_ + uint64_t(kStreams) * kFrames);
  EXPECT_EQ(publisher_->send_errors(), 0u);
  // Which way each message went (inline or queued) is the scheduler's
  // choice here; the test below makes the queued way happen for certain.
}

TEST_F(PublisherTest, MessagesEnqueuedWhileTheSocketIsHeldAreQueuedAndSentInOrder) {
  Handshake();
  // A worker's inline send is held inside the claim: it records its frame in
  // its stream's metrics under their lock, which this test holds first.
  auto held_metrics = std::make_shared<StreamMetrics>("held");
  auto queued_metrics = std::make_shared<StreamMetrics>("queued");
  std::mutex mu;
  std::condition_variable cv;
  bool locked = false, release = false;
  std::thread holder([&] {
    held_metrics->Update([&](StreamStatsSnapshot&) {
      std::unique_lock lock(mu);
      locked = true;
      cv.notify_all();
      cv.wait(lock, [&] { return release; });
    });
  });
  {
    std::unique_lock lock(mu);
    cv.wait(lock, [&] { return locked; });
  }
  const uint64_t inline_before = publisher_->messages_sent_inline();
  std::thread worker(
      [&] { EXPECT_TRUE(publisher_->Enqueue(FrameMessage("held", 0, held_metrics))); });
  // The worker's message is on the wire (counted as sent) and the worker
  // waits for the metrics' lock, the socket still claimed.
  for (int i = 0; i < 10000 && publisher_->messages_sent() < probes_ + 1; ++i)
    std::this_thread::sleep_for(1ms);
  ASSERT_EQ(publisher_->messages_sent(), probes_ + 1);
  constexpr int kQueued = 200;
  for (int q = 0; q < kQueued; ++q)
    ASSERT_TRUE(publisher_->Enqueue(FrameMessage("queued", uint64_t(q), queued_metrics)));
  // Nothing of them went out while the socket was held.
  std::this_thread::sleep_for(20ms);
  EXPECT_EQ(publisher_->messages_sent(), probes_ + 1);
  {
    std::lock_guard lock(mu);
    release = true;
  }
  cv.notify_all();
  holder.join();
  worker.join();
  auto got = Receive(1 + kQueued);
  ASSERT_EQ(got["held"].size(), 1u);
  ASSERT_EQ(got["queued"].size(), size_t(kQueued));
  for (int q = 0; q < kQueued; ++q) ASSERT_EQ(got["queued"][q], uint64_t(q));
  EXPECT_EQ(publisher_->messages_sent(), probes_ + 1 + kQueued);
  // The held worker sent its own message; the publisher thread sent the rest.
  EXPECT_EQ(publisher_->messages_sent_inline(), inline_before + 1);
  EXPECT_EQ(held_metrics->Snapshot().frames_out, 1u);
  EXPECT_EQ(queued_metrics->Snapshot().frames_out, uint64_t(kQueued));
}

TEST_F(PublisherTest, AnIdleSocketIsUsedByTheCallerAtOnce) {
  Handshake();
  auto metrics = std::make_shared<StreamMetrics>("one");
  const uint64_t inline_before = publisher_->messages_sent_inline();
  for (int q = 0; q < 50; ++q) {
    ASSERT_TRUE(publisher_->Enqueue(FrameMessage("one", uint64_t(q), metrics)));
    // Sent before Enqueue returned: nothing waits for the publisher thread.
    EXPECT_EQ(publisher_->messages_sent(), probes_ + uint64_t(q) + 1);
    auto got = Receive(1);
    ASSERT_EQ(got["one"].size(), 1u);
    EXPECT_EQ(got["one"][0], uint64_t(q));
  }
  EXPECT_EQ(publisher_->messages_sent_inline(), inline_before + 50);
}

TEST_F(PublisherTest, StopSendsWhatIsQueued) {
  Handshake();
  auto metrics = std::make_shared<StreamMetrics>("tail");
  std::vector<std::thread> workers;
  for (int s = 0; s < 2; ++s)
    workers.emplace_back([&, s] {
      for (int q = 0; q < 500; ++q)
        EXPECT_TRUE(publisher_->Enqueue(
            FrameMessage("tail" + std::to_string(s), uint64_t(q), metrics)));
    });
  for (std::thread& t : workers) t.join();
  publisher_->Stop();
  EXPECT_EQ(publisher_->messages_sent(), probes_ + 1000u);
  auto got = Receive(1000);
  EXPECT_EQ(got["tail0"].size(), 500u);
  EXPECT_EQ(got["tail1"].size(), 500u);
}

}  // namespace
}  // namespace mend::server
