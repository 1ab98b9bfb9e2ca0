#include "server/control_server.h"

#include <spdlog/spdlog.h>

#include "proto/codec.h"

namespace mend::server {

void ToWire(const StreamStatsSnapshot& s, mend::v1::StreamStats* out) {
  out->set_stream_id(s.stream_id);
  out->set_epoch(s.epoch);
  out->set_markers(static_cast<uint32_t>(s.markers));
  out->set_rate_hz(s.rate_hz);
  out->set_frames_in(s.frames_in);
  out->set_frames_out(s.frames_out);
  out->set_frames_pending(s.frames_pending);
  out->set_markers_filled(s.markers_filled);
  out->set_markers_predicted(s.markers_predicted);
  out->set_markers_unrecoverable(s.markers_unrecoverable);
  out->set_invalid_values(s.invalid_values);
  out->set_sequence_gaps(s.sequence_gaps);
  out->set_deadline_missed(s.deadline_missed);
  for (const auto& [cause, count] : s.rejects) {
    auto* r = out->add_rejects();
    r->set_cause(cause);
    r->set_count(count);
  }
  const auto summary = [](const LatencyPercentiles& p, mend::v1::LatencySummary* l) {
    l->set_count(p.count);
    l->set_p50_ns(p.p50_ns);
    l->set_p99_ns(p.p99_ns);
    l->set_p999_ns(p.p999_ns);
    l->set_max_ns(p.max_ns);
  };
  summary(s.added_latency, out->mutable_added_latency());
  summary(s.release_latency, out->mutable_release_latency());
  out->set_model_rank(static_cast<uint32_t>(s.model_rank));
  out->set_memory_bytes(s.memory_bytes);
  out->set_queue_memory_bytes(s.queue_memory_bytes);
  out->set_queue_bytes(s.queue_bytes);
  out->set_solves(s.solves);
  out->set_prepared_fits(s.prepared_fits);
  out->set_prepared_fits_taken(s.prepared_fits_taken);
  out->set_prepared_return_fits(s.prepared_return_fits);
  out->set_prepared_return_fits_taken(s.prepared_return_fits_taken);
  out->set_warms(s.warms);
  out->set_state(StreamStateName(s.state));
}

ControlServer::ControlServer(zmq::socket_t socket, Handlers handlers)
    : socket_(std::move(socket)), handlers_(std::move(handlers)) {}

ControlServer::~ControlServer() { Stop(); }

void ControlServer::Start() { thread_ = std::thread([this] { Loop(); }); }

void ControlServer::Stop() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
}

mend::v1::ControlReply ControlServer::Handle(const void* data, size_t size,
                                             const std::string& user_id) {
  mend::v1::ControlReply reply;
  auto request = proto::DecodeControlRequest(data, size);
  if (!request.ok()) {
    reply.set_ok(false);
    reply.set_error(request.status().ToString());
    return reply;
  }
  if (handlers_.authorize) {
    if (Status s = handlers_.authorize(*request, user_id); !s.ok()) {
      reply.set_ok(false);
      reply.set_error(s.ToString());
      return reply;
    }
  }
  switch (request->body_case()) {
    case mend::v1::ControlRequest::kStatus: {
      Status s = handlers_.status(request->status().stream_id(), reply.mutable_status());
      reply.set_ok(s.ok());
      if (!s.ok()) {
        reply.clear_status();
        reply.set_error(s.ToString());
      }
      break;
    }
    case mend::v1::ControlRequest::kReset: {
      const std::string& id = request->reset().stream_id();
      auto flushed = handlers_.reset(id);
      reply.set_ok(flushed.ok());
      if (flushed.ok()) {
        reply.mutable_reset()->set_stream_id(id);
        reply.mutable_reset()->set_frames_flushed(*flushed);
      } else {
        reply.set_error(flushed.status().ToString());
      }
      break;
    }
    default:
      reply.set_ok(false);
      reply.set_error("invalid argument: control request with no body");
  }
  return reply;
}

void ControlServer::Loop() {
  std::string out;
  while (!stop_.load()) {
    try {
      zmq::pollitem_t items[] = {{socket_.handle(), 0, ZMQ_POLLIN, 0}};
      zmq::poll(items, 1, std::chrono::milliseconds(50));
      if (!(items[0].revents & ZMQ_POLLIN)) continue;
      zmq::message_t request;
      if (!socket_.recv(request, zmq::recv_flags::dontwait)) continue;
      // A REP socket takes one part per request here; swallow any extra parts.
      bool extra_parts = false;
      while (request.more()) {
        zmq::message_t part;
        if (!socket_.recv(part, zmq::recv_flags::dontwait)) break;
        extra_parts = true;
      }
      requests_.fetch_add(1, std::memory_order_relaxed);
      mend::v1::ControlReply reply;
      if (extra_parts) {
        reply.set_ok(false);
        reply.set_error("invalid argument: a control request is one message part");
      } else {
        // Set by the ZAP handler (server/zap_handler.h); absent on plain sockets.
        const char* user_id = zmq_msg_gets(request.handle(), "User-Id");
        reply = Handle(request.data(), request.size(), user_id ? std::string(user_id) : std::string());
      }
      if (Status s = proto::EncodeControlReply(reply, &out); !s.ok()) {
        mend::v1::ControlReply failure;
        failure.set_ok(false);
        failure.set_error(s.ToString());
        (void)proto::EncodeControlReply(failure, &out);
      }
      socket_.send(zmq::buffer(out), zmq::send_flags::none);
    } catch (const zmq::error_t& e) {
      if (e.num() == ETERM) return;
      spdlog::error("control socket: {}", e.what());
    }
  }
}

}  // namespace mend::server
