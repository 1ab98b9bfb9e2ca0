// Scheduling priority of the calling thread (Linux: nice values are per
// thread). mendd runs its background window solves at nice 10, so they never
// compete with the per-frame path, and may run its per-frame threads (ingest,
// workers, publisher) at a higher priority than the rest of the machine
// (`--frame-threads-nice`, negative values need CAP_SYS_NICE or root).
#ifndef MEND_SERVER_THREAD_PRIORITY_H_
#define MEND_SERVER_THREAD_PRIORITY_H_

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

#include "streaming/status.h"

namespace mend::server {

// Sets the calling thread's nice value (-20 highest .. 19 lowest).
// Unavailable with the system's reason when not permitted.
inline Status SetCurrentThreadNice(int nice) {
  const auto tid = static_cast<id_t>(syscall(SYS_gettid));
  if (setpriority(PRIO_PROCESS, tid, nice) != 0)
    return Status::Unavailable("cannot set thread priority to nice " + std::to_string(nice) + ": " +
                               std::strerror(errno));
  return Status::Ok();
}

}  // namespace mend::server

#endif  // MEND_SERVER_THREAD_PRIORITY_H_
