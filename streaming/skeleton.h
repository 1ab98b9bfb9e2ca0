// Skeleton estimation: rigid marker pairs ("bones") found from the data, for
// the bone-length prior of the survey (Sec. 4.1, Eqs. 9-12) when the producer
// sent no skeleton.
//
// For every marker pair (a, b) the distance d_f = |x_{f,a} - x_{f,b}| is
// measured over the frames where both are observed; its mean is the bone
// length (survey: "computed by averaging the inter-joint distances across all
// frames where both connected joints are observable") and its standard
// deviation says how rigid the pair is. Markers on one body segment keep their
// distance to within skin motion (a few mm); pairs across a joint do not.
// A pair becomes a bone when
//   frames >= min_frames, std <= max_std_mm, std <= max_relative_std * mean,
// keeping for each marker at most `per_marker` partners (lowest std first; a
// bone counts for both ends, so a marker may end with more if others chose it).
// Cost: O(M^2 F). Pure functions; thread safe.
#ifndef MEND_STREAMING_SKELETON_H_
#define MEND_STREAMING_SKELETON_H_

#include <vector>

#include <Eigen/Core>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::streaming {

// Pairwise distance statistics over co-observed frames (M x M, symmetric).
struct PairDistances {
  Eigen::MatrixXd mean_mm;   // 0 where count == 0 (and on the diagonal)
  Eigen::MatrixXd std_mm;    // +inf where count < 2
  Eigen::MatrixXi count;     // co-observed frames
};
// x: F x 3M, observed: F x M (the library's window convention).
PairDistances ComputePairDistances(const Eigen::MatrixXd& x_mm, const Mask& observed);

struct SkeletonOptions {
  int min_frames = 30;             // co-observed frames a pair needs (>= 2)
  double max_std_mm = 6.0;         // distance std above this: not rigid (> 0)
  double max_relative_std = 0.05;  // std / mean above this: not rigid (> 0)
  int per_marker = 3;              // partners chosen per marker (>= 1)
  Status Validate() const;
};

struct EstimatedBone {
  Bone bone;            // a < b, length_mm = mean distance
  double std_mm = 0.0;  // distance standard deviation
  int frames = 0;       // co-observed frames it was measured on
};

std::vector<EstimatedBone> EstimateSkeleton(const Eigen::MatrixXd& x_mm, const Mask& observed,
                                            const SkeletonOptions& options = {});
std::vector<EstimatedBone> EstimateSkeleton(const Motion& motion, const SkeletonOptions& options = {});

// The bones alone.
std::vector<Bone> ToBones(const std::vector<EstimatedBone>& estimated);

// Fills in length_mm for bones that have 0 (unknown) from the co-observed
// frames of the window; bones never co-observed keep 0.
std::vector<Bone> ResolveBoneLengths(const std::vector<Bone>& bones, const Eigen::MatrixXd& x_mm,
                                     const Mask& observed);

}  // namespace mend::streaming

#endif  // MEND_STREAMING_SKELETON_H_
