#include "client/subscriber.h"

#include <algorithm>
#include <cerrno>
#include <string_view>
#include <utility>

#include <zmq.hpp>

#include "client/zmq_util.h"

namespace mend::client {
namespace {

std::string_view StreamIdOf(const proto::Publish& body) {
  if (const auto* f = std::get_if<proto::PublishedFrame>(&body)) return f->stream_id;
  if (const auto* d = std::get_if<proto::Description>(&body)) return d->info.stream_id;
  return std::get<proto::StreamEnded>(body).stream_id;
}

}  // namespace

Status SubscriberOptions::Validate() const {
  constexpr std::string_view kName = "SubscriberOptions";
  if (Status s = internal::CheckAtLeast(receive_high_water_mark, 0, kName,
                                        "receive_high_water_mark");
      !s.ok())
    return s;
  if (Status s = internal::CheckAtLeast(reconnect_interval_ms, 1, kName, "reconnect_interval_ms");
      !s.ok())
    return s;
  if (Status s = internal::CheckAtLeast(reconnect_interval_max_ms, 0, kName,
                                        "reconnect_interval_max_ms");
      !s.ok())
    return s;
  if (Status s = curve.Validate(); !s.ok()) {
    return Status::InvalidArgument("SubscriberOptions.curve: " + s.message());
  }
  return Status::Ok();
}

struct Subscriber::Impl {
  zmq::context_t context{1};  // declared before the socket: closes last
  zmq::socket_t socket;
  std::string endpoint;
  bool all_streams = false;
  std::vector<std::string> stream_ids;
  proto::PublishDecoder decoder;
  zmq::message_t topic;  // reused message parts
  zmq::message_t body;
  SubscriberCounters counters;

  bool Wanted(std::string_view t) const {
    if (all_streams) return true;
    return std::find(stream_ids.begin(), stream_ids.end(), t) != stream_ids.end();
  }

  // Reads the rest of a multipart message that has too many parts.
  void Drain() {
    zmq::message_t part;
    while (socket.get(zmq::sockopt::rcvmore)) {
      if (!socket.recv(part, zmq::recv_flags::dontwait)) break;
    }
  }
};

Subscriber::Subscriber(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Subscriber::Subscriber(Subscriber&&) noexcept = default;
Subscriber& Subscriber::operator=(Subscriber&&) noexcept = default;
Subscriber::~Subscriber() = default;

Result<Subscriber> Subscriber::Connect(const std::string& endpoint, const std::string& stream_id,
                                       const SubscriberOptions& options) {
  if (Status s = options.Validate(); !s.ok()) return s;
  if (!stream_id.empty()) {
    if (Status s = proto::ValidateStreamId(stream_id); !s.ok()) {
      return Status::InvalidArgument("subscriber: " + s.message());
    }
  }
  auto impl = std::make_unique<Impl>();
  impl->endpoint = endpoint;
  try {
    impl->socket = zmq::socket_t(impl->context, zmq::socket_type::sub);
    impl->socket.set(zmq::sockopt::rcvhwm, options.receive_high_water_mark);
    impl->socket.set(zmq::sockopt::linger, 0);  // a subscriber has nothing to flush
    impl->socket.set(zmq::sockopt::reconnect_ivl, options.reconnect_interval_ms);
    impl->socket.set(zmq::sockopt::reconnect_ivl_max, options.reconnect_interval_max_ms);
    internal::ApplyCurve(impl->socket, options.curve);
    impl->socket.connect(endpoint);
  } catch (const zmq::error_t& e) {
    return internal::FromZmqError(e, "subscriber: connect to '" + endpoint + "'");
  }
  Subscriber subscriber(std::move(impl));
  if (Status s = subscriber.Subscribe(stream_id); !s.ok()) return s;
  return subscriber;
}

Status Subscriber::Subscribe(const std::string& stream_id) {
  if (!stream_id.empty()) {
    if (Status s = proto::ValidateStreamId(stream_id); !s.ok()) {
      return Status::InvalidArgument("subscriber: " + s.message());
    }
  }
  try {
    impl_->socket.set(zmq::sockopt::subscribe, stream_id);
  } catch (const zmq::error_t& e) {
    return internal::FromZmqError(e, "subscriber: subscribe to '" + stream_id + "'");
  }
  if (stream_id.empty()) {
    impl_->all_streams = true;
  } else {
    impl_->stream_ids.push_back(stream_id);
  }
  return Status::Ok();
}

Result<std::optional<PublishEvent>> Subscriber::Receive(std::chrono::milliseconds timeout) {
  PublishEvent event;
  Result<bool> got = ReceiveInto(timeout, &event);
  if (!got.ok()) return got.status();
  if (!*got) return std::optional<PublishEvent>();
  return std::optional<PublishEvent>(std::move(event));
}

Result<bool> Subscriber::ReceiveInto(std::chrono::milliseconds timeout, PublishEvent* event) {
  using Clock = std::chrono::steady_clock;
  const bool forever = timeout.count() < 0;
  const Clock::time_point deadline = Clock::now() + (forever ? Clock::duration(0) : timeout);
  Impl& s = *impl_;
  try {
    while (true) {
      long wait_ms = -1;
      if (!forever) {
        const auto left = deadline - Clock::now();
        // Round up so a wait never ends just before the deadline.
        wait_ms = left <= Clock::duration(0)
                      ? 0
                      : static_cast<long>(
                            std::chrono::ceil<std::chrono::milliseconds>(left).count());
      }
      zmq_pollitem_t item{s.socket.handle(), 0, ZMQ_POLLIN, 0};
      const int ready = zmq_poll(&item, 1, wait_ms);
      if (ready < 0) {
        if (zmq_errno() == EINTR) return false;
        throw zmq::error_t();
      }
      if (ready == 0) return false;  // timeout
      if (!s.socket.recv(s.topic, zmq::recv_flags::dontwait)) continue;
      const int64_t received_ns = internal::RealtimeNowNs();
      ++s.counters.messages;
      if (!s.topic.more()) {
        ++s.counters.errors;
        return Status::Corrupt("publish message from " + s.endpoint +
                               " has 1 part; expected 2 (topic, PublishMessage)");
      }
      if (!s.socket.recv(s.body, zmq::recv_flags::dontwait)) {
        ++s.counters.errors;
        return Status::Corrupt("publish message from " + s.endpoint + " lost its second part");
      }
      if (s.body.more()) {
        s.Drain();
        ++s.counters.errors;
        return Status::Corrupt("publish message from " + s.endpoint +
                               " has more than 2 parts; expected (topic, PublishMessage)");
      }
      const std::string_view topic(static_cast<const char*>(s.topic.data()), s.topic.size());
      if (!s.Wanted(topic)) {
        ++s.counters.filtered;  // prefix match of another stream id
        continue;
      }
      if (Status d = s.decoder.DecodeInto(s.body.data(), s.body.size(), &event->body); !d.ok()) {
        ++s.counters.errors;
        return Status(d.code(), "publish message on topic '" + std::string(topic) + "': " +
                                    d.message());
      }
      if (StreamIdOf(event->body) != topic) {
        ++s.counters.errors;
        return Status::Corrupt("publish message on topic '" + std::string(topic) +
                               "' is for stream '" + std::string(StreamIdOf(event->body)) +
                               "'; the publisher must use the stream id as topic");
      }
      event->topic.assign(topic);
      event->receive_time_ns = received_ns;
      return true;
    }
  } catch (const zmq::error_t& e) {
    if (e.num() == EINTR) return false;  // a signal: like a timeout, the caller checks its flags
    return internal::FromZmqError(e, "subscriber: receive from " + s.endpoint);
  }
}

const SubscriberCounters& Subscriber::counters() const { return impl_->counters; }
const std::string& Subscriber::endpoint() const { return impl_->endpoint; }

}  // namespace mend::client
