#include "server/zap_handler.h"

#include <cstring>

#include <spdlog/spdlog.h>
#include <zmq.h>

#include "server/clock.h"

namespace mend::server {
namespace {

constexpr const char* kZapEndpoint = "inproc://zeromq.zap.01";

std::string Str(const zmq::message_t& m) { return std::string(m.data<char>(), m.size()); }

std::string ProtocolErrorText(uint32_t code) {
  switch (code) {
    case ZMQ_PROTOCOL_ERROR_ZMTP_MECHANISM_MISMATCH:
      return "security mechanism mismatch (a client without CURVE?)";
    case ZMQ_PROTOCOL_ERROR_ZMTP_CRYPTOGRAPHIC:
      return "cryptographic error (a client with the wrong server public key?)";
    default: {
      char buf[64];
      std::snprintf(buf, sizeof buf, "protocol error 0x%08x", code);
      return buf;
    }
  }
}

}  // namespace

ZapHandler::ZapHandler(zmq::context_t& context, Options options)
    : context_(context), options_(std::move(options)), log_limiter_(options_.log_interval_ns) {
  for (const auto& [domain, keys] : options_.allowed)
    counts_.emplace(domain, std::make_unique<DomainCounts>());
}

ZapHandler::~ZapHandler() { Stop(); }

Status ZapHandler::Monitor(zmq::socket_t& socket, const std::string& domain) {
  if (thread_.joinable()) return Status::FailedPrecondition("ZapHandler::Monitor after Start");
  if (!counts_.count(domain)) return Status::InvalidArgument("ZapHandler: unknown domain '" + domain + "'");
  const std::string endpoint = "inproc://mendd.zap-monitor." + domain;
  try {
    if (zmq_socket_monitor(socket.handle(), endpoint.c_str(),
                           ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL) != 0)
      return Status::Unavailable("cannot monitor the " + domain + " socket: " + zmq_strerror(errno));
    Watched w{domain, zmq::socket_t(context_, zmq::socket_type::pair)};
    w.pair.set(zmq::sockopt::linger, 0);
    w.pair.connect(endpoint);
    watched_.push_back(std::move(w));
  } catch (const zmq::error_t& e) {
    return Status::Unavailable("cannot monitor the " + domain + " socket: " + e.what());
  }
  return Status::Ok();
}

Status ZapHandler::Start() {
  try {
    zap_ = zmq::socket_t(context_, zmq::socket_type::rep);
    zap_.set(zmq::sockopt::linger, 0);
    zap_.bind(kZapEndpoint);
  } catch (const zmq::error_t& e) {
    return Status::Unavailable(std::string("cannot bind the ZAP handler ") + kZapEndpoint + ": " +
                               e.what());
  }
  thread_ = std::thread([this] { Loop(); });
  return Status::Ok();
}

void ZapHandler::Stop() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
  try {
    for (Watched& w : watched_) w.pair.close();
    zap_.close();
  } catch (const zmq::error_t&) {
  }
  watched_.clear();
}

ZapHandler::Counts ZapHandler::counts(const std::string& domain) const {
  Counts c;
  auto it = counts_.find(domain);
  if (it == counts_.end()) return c;
  c.accepted = it->second->accepted.load(std::memory_order_relaxed);
  c.refused = it->second->refused.load(std::memory_order_relaxed);
  c.failed = it->second->failed.load(std::memory_order_relaxed);
  return c;
}

std::vector<std::string> ZapHandler::domains() const {
  std::vector<std::string> out;
  for (const auto& [domain, c] : counts_) out.push_back(domain);
  return out;
}

void ZapHandler::Loop() {
  std::vector<zmq::pollitem_t> items;
  items.push_back({zap_.handle(), 0, ZMQ_POLLIN, 0});
  for (Watched& w : watched_) items.push_back({w.pair.handle(), 0, ZMQ_POLLIN, 0});
  while (!stop_.load()) {
    try {
      zmq::poll(items.data(), items.size(), std::chrono::milliseconds(50));
      if (items[0].revents & ZMQ_POLLIN) HandleZapRequest();
      for (size_t i = 0; i < watched_.size(); ++i)
        if (items[i + 1].revents & ZMQ_POLLIN) HandleMonitorEvent(watched_[i]);
    } catch (const zmq::error_t& e) {
      if (e.num() == ETERM) return;
      spdlog::error("ZAP handler: {}", e.what());
    }
  }
}

void ZapHandler::HandleZapRequest() {
  // RFC 27: version, request id, domain, address, routing id, mechanism,
  // credentials... (CURVE: one 32-byte client public key).
  std::vector<zmq::message_t> frames;
  for (;;) {
    zmq::message_t m;
    if (!zap_.recv(m, zmq::recv_flags::dontwait)) break;
    const bool more = m.more();
    frames.push_back(std::move(m));
    if (!more) break;
  }
  if (frames.empty()) return;
  const std::string version = Str(frames[0]);
  const std::string request_id = frames.size() > 1 ? Str(frames[1]) : std::string();
  const std::string domain = frames.size() > 2 ? Str(frames[2]) : std::string();
  const std::string address = frames.size() > 3 ? Str(frames[3]) : std::string();
  const std::string mechanism = frames.size() > 5 ? Str(frames[5]) : std::string();

  std::string status_code = "400", status_text = "client key not allowed", user_id;
  std::string client_key;
  if (version != "1.0" || frames.size() < 7) {
    status_text = "malformed ZAP request";
  } else if (mechanism != "CURVE") {
    status_text = "only CURVE is accepted";
  } else if (frames[6].size() == 32) {
    char z85[41] = {};
    if (zmq_z85_encode(z85, frames[6].data<uint8_t>(), 32) != nullptr) client_key = z85;
  }
  auto allowed = options_.allowed.find(domain);
  auto counts = counts_.find(domain);
  if (!client_key.empty() && allowed != options_.allowed.end() && allowed->second.count(client_key)) {
    status_code = "200";
    status_text = "OK";
    user_id = client_key;
    if (counts != counts_.end()) counts->second->accepted.fetch_add(1, std::memory_order_relaxed);
  } else {
    if (counts != counts_.end()) counts->second->refused.fetch_add(1, std::memory_order_relaxed);
    uint64_t suppressed = 0;
    if (log_limiter_.Allow(domain + "/refused", SteadyNowNs(), &suppressed))
      spdlog::warn("{} socket: refused a {} handshake from {}{}: {}{}", domain.empty() ? "?" : domain,
                   mechanism.empty() ? "?" : mechanism, address.empty() ? "?" : address,
                   client_key.empty() ? std::string() : " with client key " + client_key, status_text,
                   suppressed ? fmt::format(" ({} more since the last report)", suppressed) : "");
  }
  const std::string reply[] = {"1.0", request_id, status_code, status_text, user_id, ""};
  for (size_t i = 0; i < std::size(reply); ++i) {
    zap_.send(zmq::buffer(reply[i]),
              i + 1 < std::size(reply) ? zmq::send_flags::sndmore : zmq::send_flags::none);
  }
}

void ZapHandler::HandleMonitorEvent(Watched& w) {
  // Two frames: [uint16 event, uint32 value] and the endpoint.
  zmq::message_t event, endpoint;
  if (!w.pair.recv(event, zmq::recv_flags::dontwait)) return;
  if (event.more()) (void)w.pair.recv(endpoint, zmq::recv_flags::dontwait);
  if (event.size() < 6) return;
  uint16_t id = 0;
  uint32_t value = 0;
  std::memcpy(&id, event.data(), 2);
  std::memcpy(&value, static_cast<const char*>(event.data()) + 2, 4);
  auto counts = counts_.find(w.domain);
  if (counts != counts_.end()) counts->second->failed.fetch_add(1, std::memory_order_relaxed);
  uint64_t suppressed = 0;
  if (log_limiter_.Allow(w.domain + "/failed", SteadyNowNs(), &suppressed))
    spdlog::warn("{} socket: a handshake failed: {}{}", w.domain,
                 id == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL ? ProtocolErrorText(value)
                                                           : std::string("no detail (a client without CURVE?)"),
                 suppressed ? fmt::format(" ({} more since the last report)", suppressed) : "");
}

}  // namespace mend::server
