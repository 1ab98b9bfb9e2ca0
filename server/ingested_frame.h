// IngestedFrame: one input frame as the daemon carries it from the ingest
// socket to its stream's session: the library's Frame plus what the daemon
// measured on the way in.
#ifndef MEND_SERVER_INGESTED_FRAME_H_
#define MEND_SERVER_INGESTED_FRAME_H_

#include <cstdint>

#include "streaming/motion.h"

namespace mend::server {

struct IngestedFrame {
  streaming::Frame frame;       // sequence, capture time, positions, observed mask
  uint64_t epoch = 0;           // producer epoch the frame claims
  int64_t send_time_ns = 0;     // producer CLOCK_REALTIME stamp (0 if not set)
  int64_t receive_time_ns = 0;  // mendd CLOCK_REALTIME when read off the socket
  int64_t decode_ns = 0;        // time spent decoding its message
  int invalid_values = 0;       // markers the decoder made missing (NaN/inf coordinates)
};

}  // namespace mend::server

#endif  // MEND_SERVER_INGESTED_FRAME_H_
