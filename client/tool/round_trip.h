// One stream sent through a running mendd and received back, for the
// commands that measure what a live consumer gets (`mend bench`, `mend eval
// --via`): connects a subscriber to the stream's topic and a producer to the
// ingest endpoint, repeats the description until mendd publishes it (PUB/SUB
// drops what is published before the subscription reaches the daemon), sends
// the frames on a thread, paced or as fast as mendd takes them, and hands
// every message that comes back to the caller, in order of arrival.
#ifndef MEND_CLIENT_TOOL_ROUND_TRIP_H_
#define MEND_CLIENT_TOOL_ROUND_TRIP_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "client/curve_keys.h"
#include "client/producer.h"
#include "client/subscriber.h"
#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::tool {

struct RoundTripOptions {
  std::string ingest, publish;  // mendd's endpoints
  client::CurveKeys curve;      // empty = plain TCP
  // Frames per second sent; 0 = as fast as mendd takes them.
  double pace_hz = 0;
  // At most this many frames sent ahead of those received back (0 = no
  // limit), so a long stream sent faster than real time never fills the
  // daemon's per-stream queue.
  int64_t max_in_flight = 0;
};

class RoundTrip {
 public:
  // Connects and exchanges the description of `info` (its rate stamps the
  // frames' capture times). Unavailable when mendd never publishes it.
  static Result<std::unique_ptr<RoundTrip>> Open(const streaming::StreamInfo& info,
                                                 const RoundTripOptions& options);
  ~RoundTrip();  // stops and joins the sender
  RoundTrip(const RoundTrip&) = delete;
  RoundTrip& operator=(const RoundTrip&) = delete;

  // Sends frames 0..count-1 on a thread: frame i is frame_at(i) with sequence
  // i and capture time i / rate; then the end of stream.
  void StartSending(int64_t count, std::function<streaming::Frame(int64_t)> frame_at);
  // Calls on_event for every message until the end of stream, or until
  // nothing arrives for 10 s, or the sender fails; then joins the sender.
  // Unavailable if sending failed.
  Status ReceiveUntilEnd(const std::function<void(const client::PublishEvent&)>& on_event);

  bool ended() const { return ended_; }
  int64_t frames_received() const { return received_; }
  // The epoch's frames mendd published, as its StreamEnded says (-1: none came).
  int64_t frames_published() const { return frames_published_; }
  // CLOCK_REALTIME when the sender started (0 before).
  int64_t first_send_ns() const { return first_send_ns_; }

 private:
  RoundTrip(client::Subscriber sub, client::Producer producer, streaming::StreamInfo info,
            RoundTripOptions options, uint64_t epoch);
  void Join();

  client::Subscriber sub_;
  client::Producer producer_;
  const streaming::StreamInfo info_;
  const RoundTripOptions options_;
  const uint64_t epoch_;
  client::PublishEvent event_;
  std::thread sender_;
  std::atomic<bool> send_failed_{false}, stop_{false};
  std::atomic<int64_t> received_{0}, first_send_ns_{0};
  bool ended_ = false;
  int64_t frames_published_ = -1;
};

}  // namespace mend::tool

#endif  // MEND_CLIENT_TOOL_ROUND_TRIP_H_
