// Subscriber: receives repaired frames (and stream descriptions and ends)
// from mendd's publish endpoint.
//
// A SUB socket connecting to mendd's PUB socket. Every publish message has two
// parts, [topic = stream id, serialized mend.v1.PublishMessage]. Subscribing
// to "" receives every stream; subscribing to a stream id receives that
// stream only: ZeroMQ filters by topic prefix ("walk" would also match
// "walk2"), so the Subscriber additionally drops messages whose topic is not
// exactly one of its stream ids.
//
//   auto sub = mend::client::Subscriber::Connect("tcp://127.0.0.1:5551", "85_02");
//   while (true) {
//     auto event = sub->Receive(std::chrono::milliseconds(500));
//     if (!event.ok()) { log(event.status()); continue; }  // one bad message
//     if (!*event) continue;                                // timeout
//     if (const auto* f = (*event)->frame()) use(f->frame);
//   }
//
// Like every PUB/SUB link, a subscriber that connects late misses what was
// published before its subscription reached mendd (ZeroMQ's "slow joiner"),
// and mendd drops messages for a subscriber whose queue
// (receive_high_water_mark here plus mendd's send queue) is full.
//
// Errors: a message that does not decode (bad parts, malformed bytes, counts
// that disagree, topic and stream id that disagree) is returned as a Status
// error for that message only (kCorrupt / kInvalidArgument); the next Receive
// goes on with the next message. Unavailable means the socket itself failed.
//
// Thread safety: not thread safe (one thread uses it); each Subscriber owns
// its ZeroMQ context. Movable; a moved-from Subscriber may only be destroyed
// or assigned to.
#ifndef MEND_CLIENT_SUBSCRIBER_H_
#define MEND_CLIENT_SUBSCRIBER_H_

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "client/curve_keys.h"
#include "proto/codec.h"
#include "streaming/status.h"

namespace mend::client {

struct SubscriberOptions {
  // Messages queued at the subscriber before ZeroMQ drops new ones. Default
  // 10000 (80 s of one 120 Hz stream).
  int receive_high_water_mark = 10000;
  // Reconnect delay and backoff cap in ms (0 = no backoff). Defaults 100, 0.
  int reconnect_interval_ms = 100;
  int reconnect_interval_max_ms = 0;
  CurveKeys curve;  // optional encryption; default off

  // OK, or InvalidArgument naming the bad field.
  Status Validate() const;
};

// One decoded publish message.
struct PublishEvent {
  std::string topic;            // the first message part (the stream id)
  int64_t receive_time_ns = 0;  // CLOCK_REALTIME at this subscriber when read
  proto::Publish body;          // PublishedFrame, Description or StreamEnded

  // The body as one of its alternatives, or nullptr.
  const proto::PublishedFrame* frame() const { return std::get_if<proto::PublishedFrame>(&body); }
  const proto::Description* description() const { return std::get_if<proto::Description>(&body); }
  const proto::StreamEnded* ended() const { return std::get_if<proto::StreamEnded>(&body); }
};

// Counters since Connect.
struct SubscriberCounters {
  uint64_t messages = 0;        // publish messages read off the socket
  uint64_t filtered = 0;        // topic matched a prefix but not exactly: dropped
  uint64_t errors = 0;          // messages returned as errors
};

class Subscriber {
 public:
  // `stream_id` "" = every stream. InvalidArgument for a malformed endpoint,
  // stream id or options; Unavailable if ZeroMQ refuses the socket. The
  // connection itself is made asynchronously (mendd may start later).
  static Result<Subscriber> Connect(const std::string& endpoint, const std::string& stream_id = "",
                                    const SubscriberOptions& options = {});

  Subscriber(Subscriber&&) noexcept;
  Subscriber& operator=(Subscriber&&) noexcept;
  ~Subscriber();

  // Also receive `stream_id` (or every stream for "").
  Status Subscribe(const std::string& stream_id);

  // Waits up to `timeout` for the next message of a subscribed stream
  // (negative = forever, 0 = only what is already queued). nullopt on timeout
  // or when a signal interrupts the wait.
  Result<std::optional<PublishEvent>> Receive(std::chrono::milliseconds timeout);
  // The same, decoding into *event and reusing its storage (no allocation per
  // frame in steady state). true = *event holds a message, false = timeout.
  Result<bool> ReceiveInto(std::chrono::milliseconds timeout, PublishEvent* event);

  const SubscriberCounters& counters() const;
  const std::string& endpoint() const;

 private:
  struct Impl;
  explicit Subscriber(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace mend::client

#endif  // MEND_CLIENT_SUBSCRIBER_H_
