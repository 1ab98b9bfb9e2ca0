#include "streaming/session_timing.h"

#include <algorithm>
#include <cmath>

namespace mend::streaming {

int FramesForMilliseconds(double ms, double rate_hz) {
  return static_cast<int>(std::lround(ms * rate_hz / 1000.0));
}

Result<SessionOptions> SessionOptionsFromTiming(double rate_hz, const SessionTiming& timing) {
  if (!std::isfinite(rate_hz) || rate_hz <= 0)
    return Status::InvalidArgument("rate_hz must be > 0 (got " + std::to_string(rate_hz) + ")");
  if (!std::isfinite(timing.lookahead_ms) || timing.lookahead_ms < 0)
    return Status::InvalidArgument("lookahead_ms must be >= 0 (got " +
                                   std::to_string(timing.lookahead_ms) + ")");
  if (!std::isfinite(timing.window_ms) || timing.window_ms <= 0)
    return Status::InvalidArgument("window_ms must be > 0 (got " +
                                   std::to_string(timing.window_ms) + ")");
  auto method = ParseSessionMethod(timing.method);
  if (!method.ok()) return Status::InvalidArgument("method: " + method.status().message());
  SessionOptions options;
  options.method = *method;
  options.lookahead_frames = FramesForMilliseconds(timing.lookahead_ms, rate_hz);
  options.window_frames =
      std::max({FramesForMilliseconds(timing.window_ms, rate_hz), options.lookahead_frames + 2, 16});
  if (!std::isfinite(timing.offset_decay_ms) || timing.offset_decay_ms < 0)
    return Status::InvalidArgument("offset_decay_ms must be >= 0 (got " +
                                   std::to_string(timing.offset_decay_ms) + ")");
  options.offset_decay_frames = timing.offset_decay_ms * rate_hz / 1000.0;
  if (!std::isfinite(timing.bridge_hermite_ms) || timing.bridge_hermite_ms < 0)
    return Status::InvalidArgument("bridge_hermite_ms must be >= 0 (got " +
                                   std::to_string(timing.bridge_hermite_ms) + ")");
  options.bridge_hermite_frames = timing.bridge_hermite_ms * rate_hz / 1000.0;
  if (Status s = options.Validate(); !s.ok()) return s;
  return options;
}

}  // namespace mend::streaming
