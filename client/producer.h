// Producer: sends a stream of marker frames to mendd's ingest endpoint.
//
// A PUSH socket that connects to mendd's PULL socket; every message is one
// serialized mend.v1.IngestMessage (see proto/mend/v1/mend.proto). Send a
// description first, then frames, then (optionally) an end of stream:
//
//   auto producer = mend::client::Producer::Connect("tcp://127.0.0.1:5550");
//   if (!producer.ok()) return Fail(producer.status());
//   producer->SendDescription(info, epoch);
//   for (const Frame& f : frames) producer->SendFrame(info.stream_id, epoch, f);
//   producer->SendEnd(info.stream_id, epoch, last_sequence);
//
// Sending. ZeroMQ queues a message on the connecting side even before mendd is
// reachable, up to ProducerOptions::send_high_water_mark messages; a send
// "would block" only when that queue is full (mendd down or slower than the
// producer). The send functions return:
//   - bytes queued                      on success,
//   - an empty optional ("would block") when the message could not be queued:
//       SendMode::kDontWait: at once; SendMode::kBlock: after waiting
//       send_timeout_ms. This is not an error: the caller decides whether to
//       drop the frame, retry, or give up. Nothing was sent.
//   - a Status error                    for a frame the codec refuses
//       (InvalidArgument, e.g. wrong counts) or a broken socket (Unavailable).
// Queued is not delivered: ZeroMQ gives no acknowledgement. On destruction,
// queued messages get linger_ms to leave.
//
// Values: positions are narrowed to float32 on the wire (the codec's
// "observed values are float32-exact" contract, proto/codec.h).
//
// Thread safety: a Producer is not thread safe (one thread uses it); separate
// Producers are independent (each owns its ZeroMQ context). Movable; a
// moved-from Producer may only be destroyed or assigned to.
//
// Cost: one encode (no heap allocation in steady state) and one copy into
// ZeroMQ's queue per message; the send itself happens on ZeroMQ's I/O thread.
#ifndef MEND_CLIENT_PRODUCER_H_
#define MEND_CLIENT_PRODUCER_H_

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "client/curve_keys.h"
#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::client {

struct ProducerOptions {
  // Messages queued (not yet taken by mendd) before a send would block.
  // Default 1000: about 8 s at 120 Hz.
  int send_high_water_mark = 1000;
  // How long queued messages may keep the producer alive after it is
  // destroyed, in ms (0 = drop them at once, -1 = wait forever). Default 1000.
  int linger_ms = 1000;
  // Reconnect delay after the connection to mendd drops, in ms, and the cap of
  // its exponential backoff (0 = no backoff). Defaults 100 and 0.
  int reconnect_interval_ms = 100;
  int reconnect_interval_max_ms = 0;
  // SendMode::kBlock waits at most this long for queue space, in ms; -1 waits
  // forever (a dead daemon then blocks the producer once the queue is full).
  // Default 2000.
  int send_timeout_ms = 2000;
  // Queue only once the connection is up (ZMQ_IMMEDIATE): sends "would block"
  // while mendd is unreachable instead of filling the queue. Default false.
  bool immediate = false;
  CurveKeys curve;  // optional encryption; default off

  // OK, or InvalidArgument naming the bad field.
  Status Validate() const;
};

enum class SendMode {
  kBlock,     // wait up to send_timeout_ms for queue space
  kDontWait,  // never wait
};

// Bytes queued, or nullopt when the send would block (nothing was sent).
using SendResult = Result<std::optional<size_t>>;

class Producer {
 public:
  // Creates the socket and starts connecting (asynchronously: a daemon that is
  // not up yet is not an error). InvalidArgument for a malformed endpoint or
  // options; Unavailable if ZeroMQ refuses the socket.
  static Result<Producer> Connect(const std::string& endpoint,
                                  const ProducerOptions& options = {});

  Producer(Producer&&) noexcept;
  Producer& operator=(Producer&&) noexcept;
  ~Producer();

  // The description (validated by the codec first: a bad one never leaves).
  SendResult SendDescription(const streaming::StreamInfo& info, uint64_t epoch,
                             SendMode mode = SendMode::kBlock);
  // One frame; stamps send_time_ns with CLOCK_REALTIME as it encodes it,
  // microseconds before handing it to ZeroMQ.
  SendResult SendFrame(std::string_view stream_id, uint64_t epoch, const streaming::Frame& frame,
                       SendMode mode = SendMode::kBlock);
  SendResult SendEnd(std::string_view stream_id, uint64_t epoch, uint64_t last_sequence,
                     SendMode mode = SendMode::kBlock);
  // Arbitrary bytes as one message: for tests and tools that must send what
  // the codec would refuse (malformed messages, other schema versions).
  SendResult SendRaw(const void* data, size_t size, SendMode mode = SendMode::kBlock);

  const std::string& endpoint() const;
  // The send_time_ns stamped on the last frame sent (0 before the first).
  int64_t last_send_time_ns() const;

 private:
  struct Impl;
  explicit Producer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace mend::client

#endif  // MEND_CLIENT_PRODUCER_H_
