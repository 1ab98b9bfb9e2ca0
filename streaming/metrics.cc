#include "streaming/metrics.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <utility>

namespace mend::streaming {
namespace {

Eigen::Vector3d At(const Eigen::MatrixXd& m, int f, int k) { return m.block<1, 3>(f, 3 * k).transpose(); }

}  // namespace

FillAccuracy MeasureFill(const Motion& truth, const Mask& input_observed, const Eigen::MatrixXd& filled,
                         const std::vector<Bone>& bones, const Mask* unrecoverable,
                         const Eigen::MatrixXf* error_estimate_mm) {
  FillAccuracy a;
  const int frames = truth.frame_count();
  const int markers = truth.marker_count();
  std::vector<double> errors;
  int64_t covered = 0, with_estimate = 0;
  auto is_cut = [&](int f, int m) { return truth.observed(f, m) && !input_observed(f, m); };
  for (int f = 0; f < frames; ++f) {
    for (int m = 0; m < markers; ++m) {
      if (!is_cut(f, m)) continue;
      ++a.cut_marker_frames;
      if (unrecoverable && (*unrecoverable)(f, m)) {
        ++a.unrecoverable;
        continue;
      }
      const double e = (At(filled, f, m) - At(truth.position_mm, f, m)).norm();
      errors.push_back(e);
      if (error_estimate_mm) {
        ++with_estimate;
        if (e <= (*error_estimate_mm)(f, m)) ++covered;
      }
    }
  }
  a.scored_marker_frames = static_cast<int64_t>(errors.size());
  if (!errors.empty()) {
    double sum = 0, sq = 0;
    for (double e : errors) {
      sum += e;
      sq += e * e;
    }
    a.mean_mm = sum / errors.size();
    a.rmse_mm = std::sqrt(sq / errors.size());
    std::sort(errors.begin(), errors.end());
    a.p95_mm = errors[std::min(errors.size() - 1, static_cast<size_t>(0.95 * errors.size()))];
    a.max_mm = errors.back();
  }
  if (with_estimate > 0) a.estimate_coverage = double(covered) / double(with_estimate);

  // Jumps where a cut gap meets observed data.
  double jump_sum = 0;
  for (int m = 0; m < markers; ++m) {
    for (int f = 1; f < frames; ++f) {
      const bool prev_cut = is_cut(f - 1, m), cur_cut = is_cut(f, m);
      const bool both_true = truth.observed(f - 1, m) && truth.observed(f, m);
      if (!both_true || prev_cut == cur_cut) continue;
      if (unrecoverable && ((*unrecoverable)(f - 1, m) || (*unrecoverable)(f, m))) continue;
      const Eigen::Vector3d step_f = At(filled, f, m) - At(filled, f - 1, m);
      const Eigen::Vector3d step_t = At(truth.position_mm, f, m) - At(truth.position_mm, f - 1, m);
      const double j = (step_f - step_t).norm();
      jump_sum += j;
      a.jump_max_mm = std::max(a.jump_max_mm, j);
      ++a.jump_ends;
    }
  }
  if (a.jump_ends) a.jump_mean_mm = jump_sum / a.jump_ends;

  // Bone-length deviation on frames where a bone touches a cut marker.
  double bone_sum = 0;
  for (const Bone& b : bones) {
    double len_sum = 0;
    int len_n = 0;
    for (int f = 0; f < frames; ++f) {
      if (truth.observed(f, b.a) && truth.observed(f, b.b)) {
        len_sum += (At(truth.position_mm, f, b.a) - At(truth.position_mm, f, b.b)).norm();
        ++len_n;
      }
    }
    if (!len_n) continue;
    const double len = len_sum / len_n;
    for (int f = 0; f < frames; ++f) {
      if (!(is_cut(f, b.a) || is_cut(f, b.b))) continue;
      if (!truth.observed(f, b.a) || !truth.observed(f, b.b)) continue;
      if (unrecoverable && ((*unrecoverable)(f, b.a) || (*unrecoverable)(f, b.b))) continue;
      bone_sum += std::abs((At(filled, f, b.a) - At(filled, f, b.b)).norm() - len);
      ++a.bone_frames;
    }
  }
  if (a.bone_frames) a.bone_dev_mean_mm = bone_sum / a.bone_frames;
  return a;
}

std::vector<Bone> EstimateRigidPairs(const Motion& motion, double max_std_mm, int per_marker) {
  const int markers = motion.marker_count();
  const int frames = motion.frame_count();
  std::set<std::pair<int, int>> chosen;
  std::vector<Bone> bones;
  for (int a = 0; a < markers; ++a) {
    std::vector<std::pair<double, int>> cand;
    for (int b = 0; b < markers; ++b) {
      if (a == b) continue;
      double s = 0, s2 = 0;
      int n = 0;
      for (int f = 0; f < frames; ++f) {
        if (!motion.observed(f, a) || !motion.observed(f, b)) continue;
        const double d = (At(motion.position_mm, f, a) - At(motion.position_mm, f, b)).norm();
        s += d;
        s2 += d * d;
        ++n;
      }
      if (n < 10) continue;
      const double mean = s / n;
      const double sd = std::sqrt(std::max(0.0, s2 / n - mean * mean));
      if (sd <= max_std_mm) cand.push_back({sd, b});
    }
    std::sort(cand.begin(), cand.end());
    for (int i = 0; i < std::min<int>(per_marker, static_cast<int>(cand.size())); ++i) {
      const int b = cand[i].second;
      auto key = std::minmax(a, b);
      if (chosen.insert(key).second) bones.push_back(Bone{key.first, key.second, 0.0});
    }
  }
  return bones;
}

}  // namespace mend::streaming
