// The one mapping from a stream's timing settings in milliseconds to a
// Session's options in frames. mendd (per stream, from its rate) and
// `mend fill --method stream` both call it, so a replay through the daemon
// and an offline fill with the same --lookahead-ms run the same engine.
#ifndef MEND_STREAMING_SESSION_TIMING_H_
#define MEND_STREAMING_SESSION_TIMING_H_

#include <string>

#include "streaming/session.h"
#include "streaming/status.h"

namespace mend::streaming {

struct SessionTiming {
  double lookahead_ms = 0.0;   // 0 = causal
  double window_ms = 10000.0;  // history the models learn from (1200 frames at 120 Hz)
  std::string method = "local";  // ParseSessionMethod names
  double offset_decay_ms = 250.0;  // SessionOptions::offset_decay_frames, in time (0 = never fades)
  double bridge_hermite_ms = 125.0;  // SessionOptions::bridge_hermite_frames, in time
};

// frames = round(ms * rate_hz / 1000); the window is at least lookahead + 2
// frames and at least 16; the offset decay and the Hermite span of a bridge
// are ms * rate_hz / 1000 frames (not rounded). Every other option keeps its SessionOptions default.
// Errors (InvalidArgument naming the field): rate_hz not finite or <= 0,
// negative or non-finite milliseconds, an unknown method, or options that fail
// SessionOptions::Validate().
Result<SessionOptions> SessionOptionsFromTiming(double rate_hz, const SessionTiming& timing);

// round(ms * rate_hz / 1000), for reports.
int FramesForMilliseconds(double ms, double rate_hz);

}  // namespace mend::streaming

#endif  // MEND_STREAMING_SESSION_TIMING_H_
