#include "client/tool/round_trip.h"

#include <chrono>
#include <utility>

#include "client/tool/tool_util.h"

namespace mend::tool {

using namespace std::chrono_literals;

Result<std::unique_ptr<RoundTrip>> RoundTrip::Open(const streaming::StreamInfo& info,
                                                   const RoundTripOptions& options) {
  client::SubscriberOptions sub_options;
  sub_options.receive_high_water_mark = 1'000'000;
  sub_options.curve = options.curve;
  auto sub = client::Subscriber::Connect(options.publish, info.stream_id, sub_options);
  if (!sub.ok()) return sub.status();
  client::ProducerOptions producer_options;
  producer_options.send_high_water_mark = 100'000;
  producer_options.linger_ms = 10000;
  producer_options.curve = options.curve;
  auto producer = client::Producer::Connect(options.ingest, producer_options);
  if (!producer.ok()) return producer.status();
  const uint64_t epoch = static_cast<uint64_t>(RealtimeNowNs());

  // The subscription reaches mendd asynchronously: repeat the description
  // until it comes back (10 s at most).
  client::PublishEvent event;
  bool described = false;
  for (int attempt = 0; attempt < 40 && !described; ++attempt) {
    if (auto r = producer->SendDescription(info, epoch); !r.ok()) return r.status();
    const auto until = std::chrono::steady_clock::now() + 250ms;
    while (!described && std::chrono::steady_clock::now() < until) {
      auto got = sub->ReceiveInto(50ms, &event);
      if (got.ok() && *got && event.description()) described = true;
    }
  }
  if (!described)
    return Status::Unavailable("mendd never published the stream's description (is it running?)");
  return std::unique_ptr<RoundTrip>(
      new RoundTrip(std::move(*sub), std::move(*producer), info, options, epoch));
}

RoundTrip::RoundTrip(client::Subscriber sub, client::Producer producer, streaming::StreamInfo info,
                     RoundTripOptions options, uint64_t epoch)
    : sub_(std::move(sub)),
      producer_(std::move(producer)),
      info_(std::move(info)),
      options_(std::move(options)),
      epoch_(epoch) {}

RoundTrip::~RoundTrip() { Join(); }

void RoundTrip::Join() {
  stop_ = true;
  if (sender_.joinable()) sender_.join();
}

void RoundTrip::StartSending(int64_t count, std::function<streaming::Frame(int64_t)> frame_at) {
  Join();
  stop_ = false;
  sender_ = std::thread([this, count, frame_at = std::move(frame_at)] {
    const auto start = std::chrono::steady_clock::now();
    first_send_ns_ = RealtimeNowNs();
    for (int64_t i = 0; i < count; ++i) {
      if (options_.pace_hz > 0) {
        std::this_thread::sleep_until(
            start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                        std::chrono::duration<double>(double(i) / options_.pace_hz)));
      }
      while (options_.max_in_flight > 0 && i - received_.load() > options_.max_in_flight && !stop_)
        std::this_thread::sleep_for(200us);
      if (stop_) return;
      streaming::Frame f = frame_at(i);
      f.sequence = static_cast<uint64_t>(i);
      f.capture_time_ns = static_cast<int64_t>(double(i) * 1e9 / info_.rate_hz);
      for (;;) {
        auto r = producer_.SendFrame(info_.stream_id, epoch_, f);
        if (!r.ok()) {
          send_failed_ = true;
          return;
        }
        if (r->has_value()) break;  // else the queue was full: try again
        if (stop_) return;
      }
    }
    (void)producer_.SendEnd(info_.stream_id, epoch_, static_cast<uint64_t>(count - 1));
  });
}

Status RoundTrip::ReceiveUntilEnd(const std::function<void(const client::PublishEvent&)>& on_event) {
  auto last_message = std::chrono::steady_clock::now();
  while (!ended_) {
    auto got = sub_.ReceiveInto(100ms, &event_);
    if (!got.ok()) continue;
    if (!*got) {
      if (send_failed_ || std::chrono::steady_clock::now() - last_message > 10s) break;
      continue;
    }
    last_message = std::chrono::steady_clock::now();
    if (event_.frame()) ++received_;
    if (const auto* e = event_.ended()) {
      ended_ = true;
      frames_published_ = static_cast<int64_t>(e->frames_published);
    }
    on_event(event_);
  }
  Join();
  if (send_failed_) return Status::Unavailable("sending to " + options_.ingest + " failed");
  return Status::Ok();
}

}  // namespace mend::tool
