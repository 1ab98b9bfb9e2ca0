#include "server/stream_metrics.h"

namespace mend::server {

LatencyPercentiles LatencyPercentiles::Of(const LatencyHistogram& h) {
  LatencyPercentiles p;
  p.count = h.count();
  p.p50_ns = h.Percentile(0.50);
  p.p99_ns = h.Percentile(0.99);
  p.p999_ns = h.Percentile(0.999);
  p.max_ns = h.max_ns();
  return p;
}

const char* StreamStateName(StreamState s) {
  switch (s) {
    case StreamState::kActive: return "active";
    case StreamState::kIdle: return "idle";
    case StreamState::kEnded: return "ended";
  }
  return "unknown";
}

}  // namespace mend::server
