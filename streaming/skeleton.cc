#include "streaming/skeleton.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <utility>

namespace mend::streaming {

Status SkeletonOptions::Validate() const {
  if (min_frames < 2) return Status::InvalidArgument("skeleton min_frames must be >= 2");
  if (!(max_std_mm > 0)) return Status::InvalidArgument("skeleton max_std_mm must be > 0");
  if (!(max_relative_std > 0)) return Status::InvalidArgument("skeleton max_relative_std must be > 0");
  if (per_marker < 1) return Status::InvalidArgument("skeleton per_marker must be >= 1");
  return Status::Ok();
}

PairDistances ComputePairDistances(const Eigen::MatrixXd& x, const Mask& observed) {
  const int frames = static_cast<int>(observed.rows());
  const int markers = static_cast<int>(observed.cols());
  PairDistances d;
  d.mean_mm = Eigen::MatrixXd::Zero(markers, markers);
  d.std_mm = Eigen::MatrixXd::Constant(markers, markers, std::numeric_limits<double>::infinity());
  d.count = Eigen::MatrixXi::Zero(markers, markers);
  Eigen::MatrixXd sum = Eigen::MatrixXd::Zero(markers, markers);
  Eigen::MatrixXd sum_sq = Eigen::MatrixXd::Zero(markers, markers);
  for (int f = 0; f < frames; ++f) {
    for (int a = 0; a < markers; ++a) {
      if (!observed(f, a)) continue;
      const Eigen::Vector3d pa = x.block(f, 3 * a, 1, 3).transpose();
      for (int b = a + 1; b < markers; ++b) {
        if (!observed(f, b)) continue;
        const double dist = (pa - x.block(f, 3 * b, 1, 3).transpose()).norm();
        sum(a, b) += dist;
        sum_sq(a, b) += dist * dist;
        d.count(a, b) += 1;
      }
    }
  }
  for (int a = 0; a < markers; ++a) {
    for (int b = a + 1; b < markers; ++b) {
      const int n = d.count(a, b);
      d.count(b, a) = n;
      if (n == 0) continue;
      const double mean = sum(a, b) / n;
      d.mean_mm(a, b) = d.mean_mm(b, a) = mean;
      if (n >= 2) {
        const double var = std::max(0.0, (sum_sq(a, b) - n * mean * mean) / (n - 1));
        d.std_mm(a, b) = d.std_mm(b, a) = std::sqrt(var);
      }
    }
  }
  return d;
}

std::vector<EstimatedBone> EstimateSkeleton(const Eigen::MatrixXd& x, const Mask& observed,
                                            const SkeletonOptions& o) {
  const int markers = static_cast<int>(observed.cols());
  const PairDistances d = ComputePairDistances(x, observed);
  std::set<std::pair<int, int>> chosen;
  for (int a = 0; a < markers; ++a) {
    std::vector<std::pair<double, int>> candidates;
    for (int b = 0; b < markers; ++b) {
      if (b == a || d.count(a, b) < o.min_frames) continue;
      const double s = d.std_mm(a, b);
      if (!(s <= o.max_std_mm) || !(s <= o.max_relative_std * d.mean_mm(a, b))) continue;
      candidates.push_back({s, b});
    }
    std::sort(candidates.begin(), candidates.end());
    for (int k = 0; k < static_cast<int>(candidates.size()) && k < o.per_marker; ++k) {
      const int b = candidates[k].second;
      chosen.insert({std::min(a, b), std::max(a, b)});
    }
  }
  std::vector<EstimatedBone> out;
  for (const auto& [a, b] : chosen) {
    EstimatedBone e;
    e.bone.a = a;
    e.bone.b = b;
    e.bone.length_mm = d.mean_mm(a, b);
    e.std_mm = d.std_mm(a, b);
    e.frames = d.count(a, b);
    out.push_back(e);
  }
  return out;
}

std::vector<EstimatedBone> EstimateSkeleton(const Motion& motion, const SkeletonOptions& options) {
  return EstimateSkeleton(motion.position_mm, motion.observed, options);
}

std::vector<Bone> ToBones(const std::vector<EstimatedBone>& estimated) {
  std::vector<Bone> out;
  out.reserve(estimated.size());
  for (const EstimatedBone& e : estimated) out.push_back(e.bone);
  return out;
}

std::vector<Bone> ResolveBoneLengths(const std::vector<Bone>& bones, const Eigen::MatrixXd& x, const Mask& observed) {
  std::vector<Bone> out = bones;
  for (Bone& b : out) {
    if (b.length_mm > 0) continue;
    double sum = 0;
    int n = 0;
    for (Eigen::Index f = 0; f < observed.rows(); ++f) {
      if (!observed(f, b.a) || !observed(f, b.b)) continue;
      sum += (x.block(f, 3 * b.a, 1, 3) - x.block(f, 3 * b.b, 1, 3)).norm();
      ++n;
    }
    b.length_mm = n > 0 ? sum / n : 0.0;
  }
  return out;
}

}  // namespace mend::streaming
