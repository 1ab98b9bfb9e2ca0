// OutboundMessage: what a stream's worker hands the Publisher. The Publisher
// encodes it (the only place PublishMessage is built), stamps the publish
// time, sends it on the PUB socket (from the worker's own thread when the
// socket is free, else from the publisher thread) and records the latency in
// the stream's metrics.
#ifndef MEND_SERVER_OUTBOUND_H_
#define MEND_SERVER_OUTBOUND_H_

#include <cstdint>
#include <memory>
#include <string>

#include "streaming/motion.h"

namespace mend::server {

class StreamMetrics;

struct OutboundMessage {
  enum class Kind { kDescription, kFrame, kEnded };
  Kind kind = Kind::kFrame;
  std::string stream_id;
  uint64_t epoch = 0;
  std::shared_ptr<StreamMetrics> metrics;  // never null for frames

  // kDescription
  std::shared_ptr<const streaming::StreamInfo> info;

  // kFrame
  streaming::RepairedFrame frame;
  int64_t send_time_ns = 0;     // producer stamp, echoed
  int64_t receive_time_ns = 0;  // mendd CLOCK_REALTIME at read
  int64_t decode_ns = 0;
  int64_t fill_ns = 0;          // session time of the Push that released it
  uint32_t held_frames = 0;     // frames the session still held when it was released
  int64_t release_receive_time_ns = 0;  // receive time of the frame whose push released it;
                                        // 0: released by an end, reset or shutdown

  // kEnded
  uint64_t frames_published = 0;  // in this epoch
  std::string reason;
};

}  // namespace mend::server

#endif  // MEND_SERVER_OUTBOUND_H_
