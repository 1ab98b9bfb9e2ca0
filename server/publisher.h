// Publisher: mendd's PUB socket and its sender. Workers Enqueue()
// OutboundMessages from any thread; each is encoded (proto/codec.h), stamped
// with publish_time_ns just before encoding, sent as [topic = stream_id,
// PublishMessage] without ever blocking, and its frames out and added latency
// (publish - receive) are recorded in the stream's metrics.
//
// Who sends: ZeroMQ sockets are not thread safe, so one thread at a time
// holds the socket (the `sending_` claim, taken and released under mu_, which
// orders every use of the socket after the one before it). A worker whose
// message finds the queue empty and nobody sending sends it itself, at once:
// the frame then crosses no thread between its session and the socket (a
// thread woken from sleep costs tens of microseconds, and milliseconds when
// the machine is busy; docs/cost-rounds.md, "Through the daemon"). Otherwise
// the message is queued behind the others and the publisher thread sends the
// queue in order. A stream's messages come from its serial queue, one after the
// other, so the queue-or-send rule keeps each stream's order: a message is
// sent inline only when nothing sent before it is still waiting or in flight.
//
// Bounds: the queue holds at most `queue_capacity` messages; Enqueue returns
// false beyond that (the caller counts "publish_overflow"). The socket's
// ZMQ_SNDHWM bounds what is buffered per subscriber; past it, ZeroMQ's PUB
// drops that subscriber's messages without telling the sender (a subscriber
// detects it by comparing what it received with StreamEnded.frames_published).
//
// Thread safety: Enqueue, queued() and counters are safe from any thread;
// Start/Stop from the owner only.
#ifndef MEND_SERVER_PUBLISHER_H_
#define MEND_SERVER_PUBLISHER_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <zmq.hpp>

#include "proto/codec.h"
#include "server/outbound.h"

namespace mend::server {

class Publisher {
 public:
  // Takes a bound PUB socket. `thread_init` (optional) runs first on the
  // publisher thread (mendd sets its priority there).
  Publisher(zmq::socket_t socket, int queue_capacity, std::function<void()> thread_init = {});
  ~Publisher();
  Publisher(const Publisher&) = delete;
  Publisher& operator=(const Publisher&) = delete;

  void Start();
  // Sends everything queued, then stops the thread. Idempotent.
  void Stop();

  bool Enqueue(OutboundMessage message);

  uint64_t messages_sent() const { return sent_.load(std::memory_order_relaxed); }
  // Of messages_sent(), those the enqueuing thread sent itself.
  uint64_t messages_sent_inline() const { return sent_inline_.load(std::memory_order_relaxed); }
  uint64_t send_errors() const { return send_errors_.load(std::memory_order_relaxed); }
  uint64_t encode_errors() const { return encode_errors_.load(std::memory_order_relaxed); }

 private:
  void Loop();
  // Encodes and sends one message; only the holder of the `sending_` claim.
  // Returns whether it was sent.
  bool SendOne(OutboundMessage& message);

  zmq::socket_t socket_;
  const size_t capacity_;
  std::function<void()> thread_init_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<OutboundMessage> queue_;
  bool stopping_ = false;
  bool waiting_ = false;  // the thread sleeps on cv_: Enqueue must notify
  bool sending_ = false;  // a thread holds the socket (the publisher's or a worker's)
  std::thread thread_;
  // Used by the holder of the `sending_` claim only.
  proto::PublishEncoder encoder_;
  std::string payload_;
  std::atomic<uint64_t> sent_{0};
  std::atomic<uint64_t> sent_inline_{0};
  std::atomic<uint64_t> send_errors_{0};
  std::atomic<uint64_t> encode_errors_{0};
  // encode_ns of the previous frame, per stream (written into the next frame;
  // see mend.v1.Timing.encode_ns).
  std::vector<std::pair<std::string, int64_t>> last_encode_ns_;
};

}  // namespace mend::server

#endif  // MEND_SERVER_PUBLISHER_H_
