#include "client/producer.h"

#include <utility>

#include <zmq.hpp>

#include "client/zmq_util.h"
#include "proto/codec.h"

namespace mend::client {

Status ProducerOptions::Validate() const {
  constexpr std::string_view kName = "ProducerOptions";
  if (Status s = internal::CheckAtLeast(send_high_water_mark, 1, kName, "send_high_water_mark");
      !s.ok())
    return s;
  if (Status s = internal::CheckAtLeast(linger_ms, -1, kName, "linger_ms"); !s.ok()) return s;
  if (Status s = internal::CheckAtLeast(reconnect_interval_ms, 1, kName, "reconnect_interval_ms");
      !s.ok())
    return s;
  if (Status s = internal::CheckAtLeast(reconnect_interval_max_ms, 0, kName,
                                        "reconnect_interval_max_ms");
      !s.ok())
    return s;
  if (Status s = internal::CheckAtLeast(send_timeout_ms, -1, kName, "send_timeout_ms"); !s.ok())
    return s;
  if (Status s = curve.Validate(); !s.ok()) {
    return Status::InvalidArgument("ProducerOptions.curve: " + s.message());
  }
  return Status::Ok();
}

struct Producer::Impl {
  // Declaration order matters: the socket closes before its context.
  zmq::context_t context{1};
  zmq::socket_t socket;
  std::string endpoint;
  proto::IngestEncoder encoder;
  std::string buffer;  // reused for every message
  int64_t last_send_time_ns = 0;

  SendResult Send(const void* data, size_t size, SendMode mode) {
    try {
      const zmq::send_flags flags =
          mode == SendMode::kDontWait ? zmq::send_flags::dontwait : zmq::send_flags::none;
      zmq::send_result_t sent = socket.send(zmq::const_buffer(data, size), flags);
      if (!sent) return std::optional<size_t>();  // would block (or send timeout)
      return std::optional<size_t>(*sent);
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) return std::optional<size_t>();  // a signal: let the caller decide
      return internal::FromZmqError(e, "send to " + endpoint);
    }
  }
};

Producer::Producer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Producer::Producer(Producer&&) noexcept = default;
Producer& Producer::operator=(Producer&&) noexcept = default;
Producer::~Producer() = default;

Result<Producer> Producer::Connect(const std::string& endpoint, const ProducerOptions& options) {
  if (Status s = options.Validate(); !s.ok()) return s;
  auto impl = std::make_unique<Impl>();
  impl->endpoint = endpoint;
  try {
    impl->socket = zmq::socket_t(impl->context, zmq::socket_type::push);
    impl->socket.set(zmq::sockopt::sndhwm, options.send_high_water_mark);
    impl->socket.set(zmq::sockopt::linger, options.linger_ms);
    impl->socket.set(zmq::sockopt::reconnect_ivl, options.reconnect_interval_ms);
    impl->socket.set(zmq::sockopt::reconnect_ivl_max, options.reconnect_interval_max_ms);
    impl->socket.set(zmq::sockopt::sndtimeo, options.send_timeout_ms);
    impl->socket.set(zmq::sockopt::immediate, options.immediate);
    internal::ApplyCurve(impl->socket, options.curve);
    impl->socket.connect(endpoint);
  } catch (const zmq::error_t& e) {
    return internal::FromZmqError(e, "producer: connect to '" + endpoint + "'");
  }
  return Producer(std::move(impl));
}

SendResult Producer::SendDescription(const streaming::StreamInfo& info, uint64_t epoch,
                                     SendMode mode) {
  if (Status s = impl_->encoder.EncodeDescription(info, epoch, &impl_->buffer); !s.ok()) return s;
  return impl_->Send(impl_->buffer.data(), impl_->buffer.size(), mode);
}

SendResult Producer::SendFrame(std::string_view stream_id, uint64_t epoch,
                               const streaming::Frame& frame, SendMode mode) {
  const int64_t now_ns = internal::RealtimeNowNs();
  if (Status s = impl_->encoder.EncodeFrame(stream_id, epoch, frame, now_ns, &impl_->buffer);
      !s.ok())
    return s;
  SendResult r = impl_->Send(impl_->buffer.data(), impl_->buffer.size(), mode);
  if (r.ok() && r->has_value()) impl_->last_send_time_ns = now_ns;
  return r;
}

SendResult Producer::SendEnd(std::string_view stream_id, uint64_t epoch, uint64_t last_sequence,
                             SendMode mode) {
  if (Status s = impl_->encoder.EncodeEnd(stream_id, epoch, last_sequence, &impl_->buffer);
      !s.ok())
    return s;
  return impl_->Send(impl_->buffer.data(), impl_->buffer.size(), mode);
}

SendResult Producer::SendRaw(const void* data, size_t size, SendMode mode) {
  return impl_->Send(data, size, mode);
}

const std::string& Producer::endpoint() const { return impl_->endpoint; }
int64_t Producer::last_send_time_ns() const { return impl_->last_send_time_ns; }

}  // namespace mend::client
