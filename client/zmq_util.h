// Internal helpers shared by the client sockets (producer, subscriber,
// control client): the clock they stamp with, turning cppzmq exceptions into
// Status, and socket options common to all. Not part of the stable API.
#ifndef MEND_CLIENT_ZMQ_UTIL_H_
#define MEND_CLIENT_ZMQ_UTIL_H_

#include <cstdint>
#include <string>
#include <string_view>

#include <zmq.hpp>

#include "client/curve_keys.h"
#include "streaming/status.h"

namespace mend::client::internal {

// CLOCK_REALTIME in nanoseconds (what send_time_ns and receive times use, so
// they compare with mendd's stamps on the same host).
int64_t RealtimeNowNs();

// "connect to tcp://...: Invalid argument". Bad endpoints and protocols are
// InvalidArgument; everything else (context terminated, no memory, ...) is
// Unavailable.
Status FromZmqError(const zmq::error_t& e, std::string_view what);

// Sets the CURVE client options when keys.enabled(). Throws zmq::error_t.
void ApplyCurve(zmq::socket_t& socket, const CurveKeys& keys);

// InvalidArgument "<options>.<field> must be >= <min> (got <value>)" or OK.
Status CheckAtLeast(long long value, long long min, std::string_view options,
                    std::string_view field);

}  // namespace mend::client::internal

#endif  // MEND_CLIENT_ZMQ_UTIL_H_
