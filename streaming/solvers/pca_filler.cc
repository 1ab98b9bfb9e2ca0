#include "streaming/solvers/pca_filler.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Eigenvalues>

namespace mend::streaming::solvers {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Components, largest first, of the symmetric d x d matrix c.
struct Components {
  Eigen::MatrixXd vectors;          // d x d, columns by decreasing eigenvalue
  Eigen::VectorXd singular_values;  // sqrt of the eigenvalues, decreasing
};

Components Decompose(const Eigen::MatrixXd& c) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(c);
  Components out;
  out.vectors = eig.eigenvectors().rowwise().reverse();
  out.singular_values = eig.eigenvalues().reverse().cwiseMax(0.0).cwiseSqrt();
  return out;
}

// Smallest k whose cumulative singular-value sum reaches `share` of the total.
int ComponentsNeeded(const Eigen::VectorXd& sv, double share) {
  const double total = sv.sum();
  if (!(total > 0)) return 0;
  double run = 0;
  for (Eigen::Index k = 0; k < sv.size(); ++k) {
    run += sv(k);
    if (run >= share * total) return static_cast<int>(k + 1);
  }
  return static_cast<int>(sv.size());
}

// One weighted dual-PCA reconstruction. `y` is the reference-subtracted window
// (values under missing entries arbitrary). Columns are the coordinates of
// `markers`; `zeroed[k]` marks the markers being reconstructed; `weight[k]` the
// marker weights. Returns, for each target frame, the reconstructed
// coordinates of every marker (targets x 3|markers|, meaningful only in the
// zeroed markers' columns). *rank gets k.
Eigen::MatrixXd Reconstruct(const Eigen::MatrixXd& y, const std::vector<int>& markers,
                            const std::vector<char>& zeroed, const Eigen::VectorXd& weight,
                            const std::vector<int>& train, const std::vector<int>& targets,
                            double min_cum_sv, int* rank) {
  const Eigen::Index d = 3 * static_cast<Eigen::Index>(markers.size());
  const Eigen::Index n = static_cast<Eigen::Index>(train.size());
  Eigen::MatrixXd big_n(n, d);
  for (Eigen::Index r = 0; r < n; ++r) {
    for (size_t k = 0; k < markers.size(); ++k) {
      big_n.block(r, 3 * k, 1, 3) = y.block(train[r], 3 * markers[k], 1, 3);
    }
  }
  const Eigen::RowVectorXd mu = big_n.colwise().mean();
  big_n.rowwise() -= mu;
  Eigen::RowVectorXd sd = (big_n.colwise().squaredNorm() / static_cast<double>(n)).cwiseSqrt();
  Eigen::RowVectorXd scale(d);
  Eigen::VectorXd zero_col = Eigen::VectorXd::Ones(d);
  for (Eigen::Index j = 0; j < d; ++j) {
    if (!(sd(j) > 0)) sd(j) = 1.0;
    scale(j) = weight(j / 3) / sd(j);
    if (zeroed[j / 3]) zero_col(j) = 0.0;
  }
  big_n = big_n.array().rowwise() * scale.array();
  const Eigen::MatrixXd cov = big_n.transpose() * big_n / static_cast<double>(std::max<Eigen::Index>(n - 1, 1));
  // N0 = N with the gap coordinates zeroed, so its covariance is cov with
  // those rows and columns zeroed.
  const Eigen::MatrixXd cov0 = zero_col.asDiagonal() * cov * zero_col.asDiagonal();
  const Components full = Decompose(cov);
  const Components zero = Decompose(cov0);
  const int k = std::max(ComponentsNeeded(full.singular_values, min_cum_sv),
                         ComponentsNeeded(zero.singular_values, min_cum_sv));
  *rank = k;
  const Eigen::Index t = static_cast<Eigen::Index>(targets.size());
  Eigen::MatrixXd x0(t, d);
  for (Eigen::Index r = 0; r < t; ++r) {
    for (size_t m = 0; m < markers.size(); ++m) {
      x0.block(r, 3 * m, 1, 3) = y.block(targets[r], 3 * markers[m], 1, 3);
    }
  }
  x0.rowwise() -= mu;
  x0 = x0.array().rowwise() * (scale.array() * zero_col.transpose().array());
  Eigen::MatrixXd out = mu.replicate(t, 1);
  if (k > 0) {
    const auto vk = full.vectors.leftCols(k);
    const auto v0k = zero.vectors.leftCols(k);
    // The original's transformation T = V_k^T V0_k (see the header: the
    // literal score map V0_k^T V_k measured worse on the shared recordings).
    const Eigen::MatrixXd transform = vk.transpose() * v0k;            // k x k
    const Eigen::MatrixXd scores = (x0 * v0k) * transform;             // t x k
    Eigen::MatrixXd rec = scores * vk.transpose();                     // t x d
    rec = rec.array().rowwise() / scale.array();
    out += rec;
  }
  return out;
}

std::string JoinMarkers(const std::vector<int>& v) {
  std::string s;
  for (int m : v) s += (s.empty() ? "" : ", ") + std::to_string(m);
  return s;
}

}  // namespace

Status PcaFillerOptions::Validate() const {
  if (!(weight_scale_mm > 0) || !std::isfinite(weight_scale_mm)) {
    return Status::InvalidArgument("pca: weight_scale_mm (sigma_mm) must be a positive number of millimetres");
  }
  if (!(missing_marker_weight > 0) || !std::isfinite(missing_marker_weight)) {
    return Status::InvalidArgument("pca: missing_marker_weight (mm_weight) must be > 0");
  }
  if (!(distal_threshold > 0) || !std::isfinite(distal_threshold)) {
    return Status::InvalidArgument("pca: distal_threshold must be > 0");
  }
  if (!(min_cumulative_sv > 0 && min_cumulative_sv <= 1)) {
    return Status::InvalidArgument("pca: min_cumulative_sv (min_cum_sv) must be in (0, 1]");
  }
  if (min_training_frames < 2) return Status::InvalidArgument("pca: min_training_frames must be >= 2");
  return Status::Ok();
}

Status PcaFillerSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const Eigen::MatrixXd& x = problem.positions_mm;
  const Mask& obs = problem.observed;
  const int frames = problem.frame_count();
  const int markers = problem.marker_count();

  std::vector<int> gap_markers, complete_markers;
  for (int m = 0; m < markers; ++m) {
    (obs.col(m).all() ? complete_markers : gap_markers).push_back(m);
  }
  if (complete_markers.empty()) {
    return Status::FailedPrecondition(
        "pca: no complete marker (every marker misses at least one frame of the window), so the "
        "method's moving reference, the mean of the complete markers, is undefined");
  }
  // 1. Moving reference.
  Eigen::MatrixXd reference = Eigen::MatrixXd::Zero(frames, 3);
  for (int m : complete_markers) reference += x.middleCols(3 * m, 3);
  reference /= static_cast<double>(complete_markers.size());
  Eigen::MatrixXd y(frames, 3 * markers);
  for (int m = 0; m < markers; ++m) {
    for (int f = 0; f < frames; ++f) {
      if (obs(f, m)) {
        y.block(f, 3 * m, 1, 3) = x.block(f, 3 * m, 1, 3) - reference.row(f);
      } else {
        y.block(f, 3 * m, 1, 3).setZero();
      }
    }
  }
  // 2. Distances from each gap marker to every marker.
  const int gaps = static_cast<int>(gap_markers.size());
  Eigen::MatrixXd dist = Eigen::MatrixXd::Constant(gaps, markers, kInf);
  for (int g = 0; g < gaps; ++g) {
    const int i = gap_markers[g];
    for (int j = 0; j < markers; ++j) {
      double sum = 0;
      int n = 0;
      for (int f = 0; f < frames; ++f) {
        if (!obs(f, i) || !obs(f, j)) continue;
        sum += (x.block(f, 3 * i, 1, 3) - x.block(f, 3 * j, 1, 3)).norm();
        ++n;
      }
      if (n > 0) dist(g, j) = sum / n;
    }
    dist(g, i) = 0.0;
  }
  auto weight_of = [&](double d) {
    return std::isfinite(d) ? std::exp(-d * d / (2.0 * options_.weight_scale_mm * options_.weight_scale_mm)) : 0.0;
  };

  Eigen::MatrixXd filled = InterpolateGaps(x, obs);  // for markers the PCA cannot reach
  std::vector<int> unreached;
  int max_rank = 0;
  int reconstructed = 0;

  if (options_.strategy == PcaFillerOptions::Strategy::kR2) {
    for (int g = 0; g < gaps; ++g) {
      const int i = gap_markers[g];
      double mean_dist = 0;
      int finite = 0;
      for (int j = 0; j < markers; ++j) {
        if (std::isfinite(dist(g, j))) {
          mean_dist += dist(g, j);
          ++finite;
        }
      }
      const double threshold = options_.distal_threshold * (finite ? mean_dist / finite : 0.0);
      std::vector<int> targets;
      for (int f = 0; f < frames; ++f) {
        if (!obs(f, i)) targets.push_back(f);
      }
      std::vector<int> kept;
      for (int j = 0; j < markers; ++j) {
        if (j != i && !obs.col(j).all()) {
          if (!(dist(g, j) <= threshold)) continue;  // distal (or never seen with i)
          bool overlaps = false;
          for (int f : targets) {
            if (!obs(f, j)) {
              overlaps = true;
              break;
            }
          }
          if (overlaps) continue;
        }
        kept.push_back(j);
      }
      std::vector<int> train;
      for (int f = 0; f < frames; ++f) {
        bool all = true;
        for (int j : kept) {
          if (!obs(f, j)) {
            all = false;
            break;
          }
        }
        if (all) train.push_back(f);
      }
      if (static_cast<int>(train.size()) < options_.min_training_frames) {
        unreached.push_back(i);
        continue;
      }
      std::vector<char> zeroed(kept.size(), 0);
      Eigen::VectorXd weight(kept.size());
      for (size_t k = 0; k < kept.size(); ++k) {
        if (kept[k] == i) {
          zeroed[k] = 1;
          weight(k) = options_.missing_marker_weight;
        } else {
          weight(k) = weight_of(dist(g, kept[k]));
        }
      }
      int rank = 0;
      const Eigen::MatrixXd rec = Reconstruct(y, kept, zeroed, weight, train, targets, options_.min_cumulative_sv, &rank);
      const Eigen::Index col = std::find(kept.begin(), kept.end(), i) - kept.begin();
      for (size_t r = 0; r < targets.size(); ++r) {
        filled.block(targets[r], 3 * i, 1, 3) = rec.block(r, 3 * col, 1, 3) + reference.row(targets[r]);
      }
      max_rank = std::max(max_rank, rank);
      ++reconstructed;
    }
  } else {
    std::vector<int> all(markers);
    for (int m = 0; m < markers; ++m) all[m] = m;
    std::vector<char> zeroed(markers, 0);
    for (int i : gap_markers) zeroed[i] = 1;
    Eigen::VectorXd weight(markers);
    for (int j = 0; j < markers; ++j) {
      if (zeroed[j]) {
        weight(j) = options_.missing_marker_weight;
      } else {
        double nearest = kInf;
        for (int g = 0; g < gaps; ++g) nearest = std::min(nearest, dist(g, j));
        weight(j) = weight_of(nearest);
      }
    }
    std::vector<int> train, targets;
    for (int f = 0; f < frames; ++f) (obs.row(f).all() ? train : targets).push_back(f);
    if (static_cast<int>(train.size()) < options_.min_training_frames) {
      unreached = gap_markers;
    } else {
      int rank = 0;
      const Eigen::MatrixXd rec = Reconstruct(y, all, zeroed, weight, train, targets, options_.min_cumulative_sv, &rank);
      for (size_t r = 0; r < targets.size(); ++r) {
        for (int i : gap_markers) {
          if (!obs(targets[r], i)) filled.block(targets[r], 3 * i, 1, 3) = rec.block(r, 3 * i, 1, 3) + reference.row(targets[r]);
        }
      }
      max_rank = rank;
      reconstructed = gaps;
    }
  }

  if (reconstructed == 0) {
    return Status::FailedPrecondition("pca: no complete frame for any gap marker (fewer than " +
                                      std::to_string(options_.min_training_frames) +
                                      " frames where the marker and its kept neighbours are all seen)");
  }
  out->completed_mm = std::move(filled);
  out->summary.termination = Termination::kConverged;
  out->summary.iterations = reconstructed;
  out->summary.rank = max_rank;
  out->summary.notes = "reconstructed " + std::to_string(reconstructed) + " of " + std::to_string(gaps) +
                       " gap markers; up to " + std::to_string(max_rank) + " components";
  if (!unreached.empty()) {
    out->summary.notes += "; no complete frame for marker(s) " + JoinMarkers(unreached) +
                          ": filled by linear interpolation";
  }
  return Status::Ok();
}

Result<std::unique_ptr<WindowSolver>> MakePcaFillerSolver(const SolverParams& params) {
  PcaFillerOptions options;
  ParamReader reader("pca", params);
  std::string strategy = "r2";
  reader.Read("strategy", &strategy);
  reader.Read("sigma_mm", &options.weight_scale_mm);
  reader.Read("mm_weight", &options.missing_marker_weight);
  reader.Read("distal_threshold", &options.distal_threshold);
  reader.Read("min_cum_sv", &options.min_cumulative_sv);
  reader.Read("min_training_frames", &options.min_training_frames);
  if (Status s = reader.Finish(); !s.ok()) return s;
  if (strategy == "r1") {
    options.strategy = PcaFillerOptions::Strategy::kR1;
  } else if (strategy == "r2") {
    options.strategy = PcaFillerOptions::Strategy::kR2;
  } else {
    return Status::InvalidArgument("pca: strategy=" + strategy + " is not one of r1, r2");
  }
  if (Status s = options.Validate(); !s.ok()) return s;
  return std::unique_ptr<WindowSolver>(std::make_unique<PcaFillerSolver>(options));
}

}  // namespace mend::streaming::solvers
