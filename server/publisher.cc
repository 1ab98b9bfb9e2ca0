#include "server/publisher.h"

#include <chrono>
#include <ctime>

#include <spdlog/spdlog.h>

#include "proto/codec.h"
#include "server/clock.h"
#include "server/stream_metrics.h"

namespace mend::server {

Publisher::Publisher(zmq::socket_t socket, int queue_capacity, std::function<void()> thread_init)
    : socket_(std::move(socket)),
      capacity_(static_cast<size_t>(queue_capacity)),
      thread_init_(std::move(thread_init)) {
  queue_.reserve(256);
}

Publisher::~Publisher() { Stop(); }

void Publisher::Start() { thread_ = std::thread([this] { Loop(); }); }

void Publisher::Stop() {
  {
    std::lock_guard lock(mu_);
    stopping_ = true;
  }
  cv_.notify_one();
  if (thread_.joinable()) thread_.join();
}

bool Publisher::Enqueue(OutboundMessage message) {
  {
    std::lock_guard lock(mu_);
    if (sending_ || !queue_.empty() || stopping_) {
      if (queue_.size() >= capacity_) return false;
      queue_.push_back(std::move(message));
      // While a thread holds the socket, it wakes the publisher on release.
      if (waiting_ && !sending_) cv_.notify_one();
      return true;
    }
    sending_ = true;
  }
  // Released however SendOne ends (an exception, say out of memory while
  // encoding, must not leave the socket claimed and the queue stuck).
  struct Release {
    Publisher* p;
    ~Release() {
      std::lock_guard lock(p->mu_);
      p->sending_ = false;
      if (p->waiting_ && (!p->queue_.empty() || p->stopping_)) p->cv_.notify_one();
    }
  } release{this};
  if (SendOne(message)) sent_inline_.fetch_add(1, std::memory_order_relaxed);
  return true;
}

void Publisher::Loop() {
  if (thread_init_) thread_init_();
  std::vector<OutboundMessage> batch;
  batch.reserve(256);
  for (;;) {
    {
      std::unique_lock lock(mu_);
      waiting_ = true;
      cv_.wait(lock, [&] { return !sending_ && (stopping_ || !queue_.empty()); });
      waiting_ = false;
      if (queue_.empty()) return;  // stopping, everything sent
      sending_ = true;
      batch.swap(queue_);
    }
    for (OutboundMessage& m : batch) SendOne(m);
    batch.clear();
    std::lock_guard lock(mu_);
    sending_ = false;
  }
}

bool Publisher::SendOne(OutboundMessage& m) {
  Status status;
  bool is_frame = false;
  int64_t added_ns = 0;
  int64_t release_ns = -1;  // -1: released by an end, reset or shutdown
  switch (m.kind) {
    case OutboundMessage::Kind::kFrame: {
      int64_t* last_encode = nullptr;
      for (auto& [id, ns] : last_encode_ns_)
        if (id == m.stream_id) last_encode = &ns;
      if (!last_encode) {
        last_encode_ns_.emplace_back(m.stream_id, 0);
        last_encode = &last_encode_ns_.back().second;
      }
      proto::PublishTiming timing;
      timing.receive_time_ns = m.receive_time_ns;
      timing.decode_ns = m.decode_ns;
      timing.fill_ns = m.fill_ns;
      timing.held_frames = m.held_frames;
      timing.release_receive_time_ns = m.release_receive_time_ns;
      timing.encode_ns = *last_encode;
      const int64_t t0 = SteadyNowNs();
      timing.publish_time_ns = RealtimeNowNs();
      status = encoder_.EncodeRepaired(m.stream_id, m.epoch, m.frame, m.send_time_ns, timing,
                                       &payload_);
      *last_encode = SteadyNowNs() - t0;
      added_ns = timing.publish_time_ns - m.receive_time_ns;
      if (m.release_receive_time_ns > 0) release_ns = timing.publish_time_ns - m.release_receive_time_ns;
      is_frame = true;
      break;
    }
    case OutboundMessage::Kind::kDescription:
      status = encoder_.EncodeDescription(*m.info, m.epoch, &payload_);
      break;
    case OutboundMessage::Kind::kEnded: {
      std::erase_if(last_encode_ns_, [&](const auto& e) { return e.first == m.stream_id; });
      proto::StreamEnded ended;
      ended.stream_id = m.stream_id;
      ended.epoch = m.epoch;
      ended.frames_published = m.frames_published;
      ended.reason = m.reason;
      status = encoder_.EncodeEnded(ended, &payload_);
      break;
    }
  }
  if (!status.ok()) {
    encode_errors_.fetch_add(1, std::memory_order_relaxed);
    if (m.metrics) m.metrics->AddReject("encode_error");
    spdlog::error("stream '{}': cannot encode an outgoing message: {}", m.stream_id,
                  status.ToString());
    return false;
  }
  try {
    auto r1 = socket_.send(zmq::buffer(m.stream_id), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    auto r2 = r1 ? socket_.send(zmq::buffer(payload_), zmq::send_flags::dontwait)
                 : zmq::send_result_t{};
    if (r1 && r2) {
      sent_.fetch_add(1, std::memory_order_relaxed);
      if (is_frame && m.metrics) m.metrics->RecordPublished(added_ns, release_ns);
      return true;
    }
    send_errors_.fetch_add(1, std::memory_order_relaxed);
    if (m.metrics) m.metrics->AddReject("send_error");
  } catch (const zmq::error_t& e) {
    send_errors_.fetch_add(1, std::memory_order_relaxed);
    if (m.metrics) m.metrics->AddReject("send_error");
    spdlog::error("publish socket: send failed: {}", e.what());
  }
  return false;
}

}  // namespace mend::server
