#include "client/control_client.h"

#include <cerrno>
#include <utility>

#include <zmq.hpp>

#include "client/zmq_util.h"
#include "proto/codec.h"

namespace mend::client {

::mend::Status ControlClientOptions::Validate() const {
  if (timeout.count() < 1) {
    return ::mend::Status::InvalidArgument("ControlClientOptions.timeout must be >= 1 ms (got " +
                                           std::to_string(timeout.count()) + ")");
  }
  if (timeout.count() > INT32_MAX) {
    return ::mend::Status::InvalidArgument("ControlClientOptions.timeout is too large");
  }
  if (::mend::Status s = curve.Validate(); !s.ok()) {
    return ::mend::Status::InvalidArgument("ControlClientOptions.curve: " + s.message());
  }
  return ::mend::Status::Ok();
}

struct ControlClient::Impl {
  zmq::context_t context{1};  // before the socket: closes last
  zmq::socket_t socket;
  std::string endpoint;
  ControlClientOptions options;
  uint64_t resets = 0;

  // Throws zmq::error_t.
  void OpenSocket() {
    zmq::socket_t s(context, zmq::socket_type::req);
    s.set(zmq::sockopt::linger, 0);  // an abandoned request must not keep us alive
    s.set(zmq::sockopt::sndtimeo, static_cast<int>(options.timeout.count()));
    internal::ApplyCurve(s, options.curve);
    s.connect(endpoint);
    socket = std::move(s);  // closes the previous socket, if any
  }

  ::mend::Status ResetSocket(const std::string& why) {
    ++resets;
    try {
      OpenSocket();
    } catch (const zmq::error_t& e) {
      return internal::FromZmqError(e, "control: reopen socket to " + endpoint);
    }
    return ::mend::Status::Unavailable(why);
  }

  Result<mend::v1::ControlReply> Call(const std::string& request_bytes) {
    const std::string no_reply = "no reply from mendd at " + endpoint + " within " +
                                 std::to_string(options.timeout.count()) +
                                 " ms (is mendd running and is this its control endpoint?)";
    try {
      if (!socket.send(zmq::buffer(request_bytes), zmq::send_flags::none)) {
        return ResetSocket(no_reply);
      }
      zmq_pollitem_t item{socket.handle(), 0, ZMQ_POLLIN, 0};
      const int ready = zmq_poll(&item, 1, static_cast<long>(options.timeout.count()));
      if (ready < 0) {
        const int err = zmq_errno();
        return ResetSocket(std::string("control: waiting for mendd at ") + endpoint + ": " +
                           zmq_strerror(err));
      }
      if (ready == 0) return ResetSocket(no_reply);
      zmq::message_t reply;
      if (!socket.recv(reply, zmq::recv_flags::dontwait)) return ResetSocket(no_reply);
      if (reply.more()) {
        return ResetSocket("control: reply from " + endpoint + " has more than one part");
      }
      Result<mend::v1::ControlReply> decoded = proto::DecodeControlReply(reply.data(), reply.size());
      if (!decoded.ok()) {
        return ::mend::Status(decoded.status().code(),
                              "control: reply from " + endpoint + ": " + decoded.status().message());
      }
      return decoded;
    } catch (const zmq::error_t& e) {
      // The REQ state machine may be stuck mid-request: start over.
      (void)ResetSocket("");
      return internal::FromZmqError(e, "control: request to " + endpoint);
    }
  }
};

ControlClient::ControlClient(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ControlClient::ControlClient(ControlClient&&) noexcept = default;
ControlClient& ControlClient::operator=(ControlClient&&) noexcept = default;
ControlClient::~ControlClient() = default;

Result<ControlClient> ControlClient::Connect(const std::string& endpoint,
                                             const ControlClientOptions& options) {
  if (::mend::Status s = options.Validate(); !s.ok()) return s;
  auto impl = std::make_unique<Impl>();
  impl->endpoint = endpoint;
  impl->options = options;
  try {
    impl->OpenSocket();
  } catch (const zmq::error_t& e) {
    return internal::FromZmqError(e, "control: connect to '" + endpoint + "'");
  }
  return ControlClient(std::move(impl));
}

Result<mend::v1::ControlReply> ControlClient::Call(const mend::v1::ControlRequest& request) {
  std::string bytes;
  if (!request.SerializeToString(&bytes)) {
    return ::mend::Status::Internal("control: cannot serialize the request");
  }
  return impl_->Call(bytes);
}

Result<mend::v1::StatusReply> ControlClient::Status(std::string_view stream_id) {
  std::string bytes;
  if (::mend::Status s = proto::EncodeStatusRequest(stream_id, &bytes, impl_->options.token);
      !s.ok())
    return s;
  Result<mend::v1::ControlReply> reply = impl_->Call(bytes);
  if (!reply.ok()) return reply.status();
  if (!reply->ok()) {
    return ::mend::Status::FailedPrecondition("mendd refused status request: " + reply->error());
  }
  if (!reply->has_status()) {
    return ::mend::Status::Corrupt("mendd answered a status request without a status body");
  }
  return std::move(*reply->mutable_status());
}

Result<mend::v1::ResetStreamReply> ControlClient::Reset(std::string_view stream_id) {
  std::string bytes;
  if (::mend::Status s = proto::EncodeResetRequest(stream_id, &bytes, impl_->options.token);
      !s.ok())
    return s;
  Result<mend::v1::ControlReply> reply = impl_->Call(bytes);
  if (!reply.ok()) return reply.status();
  if (!reply->ok()) {
    return ::mend::Status::FailedPrecondition("mendd refused to reset stream '" +
                                              std::string(stream_id) + "': " + reply->error());
  }
  if (!reply->has_reset()) {
    return ::mend::Status::Corrupt("mendd answered a reset request without a reset body");
  }
  return std::move(*reply->mutable_reset());
}

const std::string& ControlClient::endpoint() const { return impl_->endpoint; }
uint64_t ControlClient::socket_resets() const { return impl_->resets; }

}  // namespace mend::client
