#include "streaming/motion.h"

#include <algorithm>

namespace mend::streaming {

const char* MarkerStateName(MarkerState s) {
  switch (s) {
    case MarkerState::kObserved: return "observed";
    case MarkerState::kFilled: return "filled";
    case MarkerState::kPredicted: return "predicted";
    case MarkerState::kUnrecoverable: return "unrecoverable";
  }
  return "unknown";
}

void Motion::Resize(int frames, int markers) {
  if (static_cast<int>(labels.size()) != markers) labels.resize(markers);
  position_mm = Eigen::MatrixXd::Zero(frames, 3 * markers);
  observed = Mask::Constant(frames, markers, false);
}

Frame Motion::FrameAt(int f) const {
  Frame frame;
  frame.sequence = static_cast<uint64_t>(f);
  frame.capture_time_ns =
      rate_hz > 0 ? static_cast<int64_t>(static_cast<double>(f) * 1e9 / rate_hz) : 0;
  frame.position_mm = position_mm.row(f).transpose();
  frame.observed.resize(marker_count());
  for (int m = 0; m < marker_count(); ++m) frame.observed[m] = observed(f, m) ? 1 : 0;
  return frame;
}

GapReport ComputeGapReport(const Mask& observed) {
  GapReport r;
  const int frames = static_cast<int>(observed.rows());
  const int markers = static_cast<int>(observed.cols());
  r.marker_frames = int64_t(frames) * markers;
  r.missing_per_marker.assign(markers, 0);
  for (int m = 0; m < markers; ++m) {
    int run = 0;
    for (int f = 0; f <= frames; ++f) {
      const bool missing = f < frames && !observed(f, m);
      if (missing) {
        ++run;
        ++r.missing_per_marker[m];
      } else if (run > 0) {
        r.gap_lengths.push_back(run);
        run = 0;
      }
    }
  }
  for (int f = 0; f < frames; ++f) {
    r.max_missing_in_one_frame =
        std::max(r.max_missing_in_one_frame, int((!observed.row(f)).count()));
  }
  for (int v : r.missing_per_marker) r.missing_marker_frames += v;
  std::sort(r.gap_lengths.begin(), r.gap_lengths.end());
  r.gap_count = static_cast<int>(r.gap_lengths.size());
  return r;
}

}  // namespace mend::streaming
