// Accuracy of a fill against ground truth, as `mend eval` reports it.
//
// All figures are over the "cut" marker-frames: observed in the truth, missing
// in the input the filler saw. 3D error e = |filled - truth| (mm).
//   mean, RMSE = sqrt(mean e^2), p95, max;
//   jump at gap ends: for each gap of a marker [g0, g1) and each end where the
//     marker is observed on the other side, the mismatch of the one-frame step
//     across the boundary, |(x_f(g1) - x_f(g1-1)) - (x_t(g1) - x_t(g1-1))|
//     (and the same at g0), i.e. how far the fill breaks the trajectory's
//     velocity where it meets the real data; mean and max over ends;
//   bone-length deviation: for every bone (a, b) with at least one of a, b cut
//     in a frame, | |x_f(a) - x_f(b)| - L_ab | with L_ab the bone's mean length
//     in the truth (survey Eq. 9); mean over such bone-frames.
//   unrecoverable: cut marker-frames the filler declared unrecoverable (they
//     are left out of the error figures and counted instead).
//   error-estimate calibration: share of cut marker-frames whose true error is
//     at most the filler's own estimate (when it gives one).
#ifndef MEND_STREAMING_METRICS_H_
#define MEND_STREAMING_METRICS_H_

#include <vector>

#include "streaming/motion.h"

namespace mend::streaming {

struct FillAccuracy {
  int64_t cut_marker_frames = 0;
  int64_t scored_marker_frames = 0;
  int64_t unrecoverable = 0;
  double mean_mm = 0, rmse_mm = 0, p95_mm = 0, max_mm = 0;
  double jump_mean_mm = 0, jump_max_mm = 0;
  int jump_ends = 0;
  double bone_dev_mean_mm = 0;
  int64_t bone_frames = 0;
  double estimate_coverage = -1;  // -1: no estimates given
};

// `truth` complete where truth.observed; `input_observed` the mask the filler
// saw; `filled` the filler's output (same shape). `unrecoverable` (optional,
// frames x markers) marks entries to leave out; `error_estimate_mm` (optional,
// frames x markers) the filler's estimates. `bones` may be empty.
FillAccuracy MeasureFill(const Motion& truth, const Mask& input_observed,
                         const Eigen::MatrixXd& filled, const std::vector<Bone>& bones,
                         const Mask* unrecoverable = nullptr,
                         const Eigen::MatrixXf* error_estimate_mm = nullptr);

// Bones estimated from a complete recording: for each marker, the partners
// whose distance varies least (std below `max_std_mm`, at most `per_marker`).
std::vector<Bone> EstimateRigidPairs(const Motion& motion, double max_std_mm = 5.0,
                                     int per_marker = 2);

}  // namespace mend::streaming

#endif  // MEND_STREAMING_METRICS_H_
