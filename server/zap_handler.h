// ZapHandler: mendd's authenticator for CURVE (ZeroMQ Authentication Protocol,
// RFC 27). It binds the REP socket inproc://zeromq.zap.01 on the daemon's
// context and runs on its own thread; libzmq asks it about every CURVE
// handshake on a socket of that context, with the socket's ZMQ_ZAP_DOMAIN
// ("ingest", "publish", "control") and the client's public key. It accepts a
// key only if it is on that domain's allowlist; the accepted key (Z85) becomes
// the connection's User-Id, which every message received from it carries
// (zmq_msg_gets "User-Id": the control socket tells admins from readers).
//
// It also watches each socket's handshake failures through a socket monitor
// (a plain client talking to a CURVE socket, a client with the wrong server
// key, garbage): those never reach ZAP. Both are counted per domain and
// logged at most once per log interval per domain and kind.
//
// Ordering (libzmq accepts every CURVE client when no handler is bound):
// Monitor() each socket, then Start(), then bind the sockets; close the
// sockets before Stop().
//
// Cost: nothing per message; one request per connection handshake.
// Thread safety: Monitor/Start/Stop from the owning thread; counts() from any.
#ifndef MEND_SERVER_ZAP_HANDLER_H_
#define MEND_SERVER_ZAP_HANDLER_H_

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <zmq.hpp>

#include "server/rate_limiter.h"
#include "streaming/status.h"

namespace mend::server {

class ZapHandler {
 public:
  struct Options {
    // ZAP domain -> the client public keys (Z85) it accepts. A handshake on
    // a domain not listed here is refused.
    std::map<std::string, std::set<std::string>> allowed;
    int64_t log_interval_ns = 10'000'000'000;
  };
  struct Counts {
    uint64_t accepted = 0;  // handshakes whose key is allowlisted
    uint64_t refused = 0;   // CURVE handshakes with a key not on the allowlist
    uint64_t failed = 0;    // handshakes that broke before ZAP (wrong mechanism, bad keys)
  };

  ZapHandler(zmq::context_t& context, Options options);
  ~ZapHandler();
  ZapHandler(const ZapHandler&) = delete;
  ZapHandler& operator=(const ZapHandler&) = delete;

  // Watches `socket`'s handshake failures under `domain` (one of Options::
  // allowed). Before Start(). Unavailable if the monitor cannot be set up.
  Status Monitor(zmq::socket_t& socket, const std::string& domain);
  // Binds inproc://zeromq.zap.01 and starts the thread. Unavailable when the
  // endpoint is taken (another handler on this context).
  Status Start();
  void Stop();  // idempotent

  Counts counts(const std::string& domain) const;
  std::vector<std::string> domains() const;

 private:
  struct DomainCounts {
    std::atomic<uint64_t> accepted{0}, refused{0}, failed{0};
  };
  struct Watched {
    std::string domain;
    zmq::socket_t pair;
  };
  void Loop();
  void HandleZapRequest();
  void HandleMonitorEvent(Watched& w);

  zmq::context_t& context_;
  Options options_;
  std::map<std::string, std::unique_ptr<DomainCounts>> counts_;
  zmq::socket_t zap_;
  std::vector<Watched> watched_;
  RateLimiter log_limiter_;  // the handler thread only
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace mend::server

#endif  // MEND_SERVER_ZAP_HANDLER_H_
