// The daemon's two clocks, in nanoseconds: CLOCK_REALTIME for timestamps that
// travel (receive/publish times, comparable with a producer on the same host)
// and a monotonic clock for durations, timeouts and log intervals.
#ifndef MEND_SERVER_CLOCK_H_
#define MEND_SERVER_CLOCK_H_

#include <cstdint>
#include <ctime>

namespace mend::server {

inline int64_t RealtimeNowNs() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

inline int64_t SteadyNowNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return int64_t(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace mend::server

#endif  // MEND_SERVER_CLOCK_H_
