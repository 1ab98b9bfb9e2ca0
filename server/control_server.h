// ControlServer: the thread that owns mendd's REP control socket. Every
// request gets exactly one reply (REP requires it): StatusRequest -> the
// daemon's statistics, ResetStreamRequest -> the stream flushed and its model
// restarted; bytes that do not decode, or a request for an unknown stream,
// get ok = false and an error message; so does a request Handlers::authorize
// refuses (e.g. a reset from a client that is not an admin).
//
// Thread safety: the handlers run on the control thread; they must be safe to
// call concurrently with the rest of the daemon.
#ifndef MEND_SERVER_CONTROL_SERVER_H_
#define MEND_SERVER_CONTROL_SERVER_H_

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <thread>

#include <zmq.hpp>

#include "mend/v1/mend.pb.h"
#include "server/stream_metrics.h"
#include "streaming/status.h"

namespace mend::server {

class ControlServer {
 public:
  struct Handlers {
    // Fills the reply for `stream_id` ("" = every stream); NotFound for an
    // unknown stream.
    std::function<Status(const std::string& stream_id, mend::v1::StatusReply*)> status;
    // Resets a stream; returns frames flushed. NotFound for an unknown stream.
    std::function<Result<uint64_t>(const std::string& stream_id)> reset;
    // Optional access check, asked before every decoded request. `user_id`
    // is the connection's ZAP User-Id (with CURVE: the client's public key,
    // Z85), "" on a plain socket. A non-OK status is the reply's error and
    // the request is not run.
    std::function<Status(const mend::v1::ControlRequest& request, const std::string& user_id)>
        authorize;
  };

  // Takes a bound REP socket.
  ControlServer(zmq::socket_t socket, Handlers handlers);
  ~ControlServer();
  ControlServer(const ControlServer&) = delete;
  ControlServer& operator=(const ControlServer&) = delete;

  void Start();
  void Stop();  // idempotent; answers the request in progress first

  uint64_t requests() const { return requests_.load(std::memory_order_relaxed); }

 private:
  void Loop();
  mend::v1::ControlReply Handle(const void* data, size_t size, const std::string& user_id);

  zmq::socket_t socket_;
  Handlers handlers_;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> requests_{0};
  std::thread thread_;
};

// Writes a stream's statistics into the wire form.
void ToWire(const StreamStatsSnapshot& s, mend::v1::StreamStats* out);

}  // namespace mend::server

#endif  // MEND_SERVER_CONTROL_SERVER_H_
