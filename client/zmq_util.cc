#include "client/zmq_util.h"

#include <cerrno>
#include <ctime>

namespace mend::client::internal {

int64_t RealtimeNowNs() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

Status FromZmqError(const zmq::error_t& e, std::string_view what) {
  std::string message = std::string(what) + ": " + e.what();
  switch (e.num()) {
    case EINVAL:
    case EPROTONOSUPPORT:
    case ENOCOMPATPROTO:
      return Status::InvalidArgument(std::move(message));
    default:
      return Status::Unavailable(std::move(message));
  }
}

void ApplyCurve(zmq::socket_t& socket, const CurveKeys& keys) {
  if (!keys.enabled()) return;
  socket.set(zmq::sockopt::curve_serverkey, keys.server_public_key);
  socket.set(zmq::sockopt::curve_publickey, keys.client_public_key);
  socket.set(zmq::sockopt::curve_secretkey, keys.client_secret_key);
}

Status CheckAtLeast(long long value, long long min, std::string_view options,
                    std::string_view field) {
  if (value >= min) return Status::Ok();
  return Status::InvalidArgument(std::string(options) + "." + std::string(field) +
                                 " must be >= " + std::to_string(min) + " (got " +
                                 std::to_string(value) + ")");
}

}  // namespace mend::client::internal
