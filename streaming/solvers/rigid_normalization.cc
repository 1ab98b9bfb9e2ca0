#include "streaming/solvers/rigid_normalization.h"

#include <cmath>
#include <cstdio>

namespace mend::streaming::solvers {

Status RigidNormalizationOptions::Validate() const {
  if (passes < 1) return Status::InvalidArgument("rigid passes must be >= 1");
  if (!(weight_floor_mm > 0)) return Status::InvalidArgument("rigid weight_floor_mm must be > 0");
  if (!(gappy_weight >= 0) || gappy_weight > 1) return Status::InvalidArgument("rigid gappy_weight must be in [0, 1]");
  return Status::Ok();
}

namespace {

Eigen::Matrix3Xd FrameMarkers(const Eigen::MatrixXd& x, int f) {
  const int markers = static_cast<int>(x.cols() / 3);
  Eigen::Matrix3Xd p(3, markers);
  for (int m = 0; m < markers; ++m) p.col(m) = x.block(f, 3 * m, 1, 3).transpose();
  return p;
}

}  // namespace

Eigen::MatrixXd TransformWindow(const Eigen::MatrixXd& x, const std::vector<RigidTransform>& transforms,
                                bool inverse) {
  Eigen::MatrixXd out(x.rows(), x.cols());
  const Eigen::Index markers = x.cols() / 3;
  for (Eigen::Index f = 0; f < x.rows(); ++f) {
    const RigidTransform& t = transforms[f];
    for (Eigen::Index m = 0; m < markers; ++m) {
      const Eigen::Vector3d p = x.block(f, 3 * m, 1, 3).transpose();
      out.block(f, 3 * m, 1, 3) = (inverse ? t.ApplyInverse(p) : t.Apply(p)).transpose();
    }
  }
  return out;
}

RigidAlignment AlignWindow(const Eigen::MatrixXd& x, const Mask& observed, const RigidNormalizationOptions& o,
                           const Eigen::VectorXd& prior_weights) {
  const int frames = static_cast<int>(x.rows());
  const int markers = static_cast<int>(observed.cols());
  RigidAlignment a;
  a.frame_to_reference.assign(frames, RigidTransform());
  Eigen::VectorXd prior =
      prior_weights.size() == markers ? prior_weights : Eigen::VectorXd(Eigen::VectorXd::Ones(markers));
  {
    // Markers with gaps would make the fit depend on which markers a frame
    // shows; when enough markers are seen throughout, align on those.
    int complete = 0;
    for (int m = 0; m < markers; ++m) {
      if (prior(m) > 0 && observed.col(m).count() == frames) ++complete;
    }
    if (complete >= 3) {
      for (int m = 0; m < markers; ++m) {
        if (observed.col(m).count() < frames) prior(m) *= o.gappy_weight;
      }
    }
  }
  a.weights = prior;
  if (frames == 0 || markers == 0) {
    a.reference = Eigen::Matrix3Xd::Zero(3, markers);
    return a;
  }
  // First reference: the best-seen frame, its gaps interpolated.
  int best = 0;
  for (int f = 1; f < frames; ++f) {
    if (observed.row(f).count() > observed.row(best).count()) best = f;
  }
  const Eigen::MatrixXd interpolated = InterpolateGaps(x, observed);
  a.reference = FrameMarkers(interpolated, best);
  {
    const Eigen::Vector3d c = a.reference.rowwise().mean();
    a.reference.colwise() -= c;
  }
  std::vector<bool> good(frames, false);
  for (int pass = 0; pass < o.passes; ++pass) {
    // Fit every frame.
    for (int f = 0; f < frames; ++f) {
      const int n = static_cast<int>(observed.row(f).count());
      if (n == 0) continue;
      int positive = 0;
      Eigen::Matrix3Xd from(3, n), to(3, n);
      Eigen::VectorXd w(n);
      int k = 0;
      for (int m = 0; m < markers; ++m) {
        if (!observed(f, m)) continue;
        from.col(k) = x.block(f, 3 * m, 1, 3).transpose();
        to.col(k) = a.reference.col(m);
        w(k) = o.weighted ? a.weights(m) : prior(m);
        positive += w(k) > 0 ? 1 : 0;
        ++k;
      }
      a.frame_to_reference[f] = FitRigid(from, to, w);
      good[f] = positive >= 3;
    }
    // Frames without a usable rotation borrow the nearest good frame's, and
    // re-fit only the translation.
    int last_good = -1;
    std::vector<int> nearest(frames, -1);
    for (int f = 0; f < frames; ++f) {
      if (good[f]) last_good = f;
      nearest[f] = last_good;
    }
    int next_good = -1;
    for (int f = frames - 1; f >= 0; --f) {
      if (good[f]) {
        next_good = f;
        continue;
      }
      int g = nearest[f];
      if (next_good >= 0 && (g < 0 || next_good - f < f - g)) g = next_good;
      if (g < 0) continue;  // no good frame at all: identity rotations
      RigidTransform t;
      t.rotation = a.frame_to_reference[g].rotation;
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      double wsum = 0;
      for (int m = 0; m < markers; ++m) {
        if (!observed(f, m)) continue;
        const double w = o.weighted ? a.weights(m) : prior(m);
        sum += w * (a.reference.col(m) - t.rotation * x.block(f, 3 * m, 1, 3).transpose());
        wsum += w;
      }
      if (!(wsum > 0)) {
        // No weighted marker visible: the translation from all visible ones.
        for (int m = 0; m < markers; ++m) {
          if (!observed(f, m)) continue;
          sum += a.reference.col(m) - t.rotation * x.block(f, 3 * m, 1, 3).transpose();
          wsum += 1.0;
        }
      }
      t.translation = wsum > 0 ? Eigen::Vector3d(sum / wsum) : a.frame_to_reference[g].translation;
      a.frame_to_reference[f] = t;
    }
    // New reference and weights from the aligned observations.
    Eigen::Matrix3Xd sum = Eigen::Matrix3Xd::Zero(3, markers);
    Eigen::VectorXd count = Eigen::VectorXd::Zero(markers);
    for (int f = 0; f < frames; ++f) {
      for (int m = 0; m < markers; ++m) {
        if (!observed(f, m)) continue;
        sum.col(m) += a.frame_to_reference[f].Apply(x.block(f, 3 * m, 1, 3).transpose());
        count(m) += 1;
      }
    }
    for (int m = 0; m < markers; ++m) {
      if (count(m) > 0) a.reference.col(m) = sum.col(m) / count(m);
    }
    Eigen::VectorXd sq = Eigen::VectorXd::Zero(markers);
    double total_sq = 0, total_n = 0;
    for (int f = 0; f < frames; ++f) {
      for (int m = 0; m < markers; ++m) {
        if (!observed(f, m)) continue;
        const double d2 =
            (a.frame_to_reference[f].Apply(x.block(f, 3 * m, 1, 3).transpose()) - a.reference.col(m)).squaredNorm();
        sq(m) += d2;
        total_sq += d2;
        total_n += 1;
      }
    }
    const double floor2 = o.weight_floor_mm * o.weight_floor_mm;
    for (int m = 0; m < markers; ++m) {
      const double var = count(m) > 0 ? sq(m) / count(m) : 1e12;
      a.weights(m) = prior(m) / (var + floor2);
    }
    if (a.weights.maxCoeff() > 0) a.weights /= a.weights.maxCoeff();
    a.rms_residual_mm = total_n > 0 ? std::sqrt(total_sq / total_n) : 0.0;
  }
  return a;
}

Status RigidNormalizedSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const RigidAlignment align = AlignWindow(problem.positions_mm, problem.observed, options_);
  const Eigen::MatrixXd aligned = TransformWindow(problem.positions_mm, align.frame_to_reference, false);
  WarmStart warm;
  WindowProblem inner(aligned, problem.observed);
  inner.skeleton = problem.skeleton;  // bone lengths are rigid invariants
  if (problem.warm_start != nullptr && problem.warm_start->completed_mm.size() != 0) {
    warm.completed_mm = TransformWindow(problem.warm_start->completed_mm, align.frame_to_reference, false);
    inner.warm_start = &warm;
  }
  Result<WindowSolution> solved = inner_->Solve(inner);
  if (!solved.ok()) return solved.status();
  out->summary = solved->summary;
  out->completed_mm = TransformWindow(solved->completed_mm, align.frame_to_reference, true);
  char note[96];
  std::snprintf(note, sizeof note, "rigid: %d passes, rms residual %.1f mm", options_.passes, align.rms_residual_mm);
  out->summary.notes += (out->summary.notes.empty() ? "" : "; ") + std::string(note);
  if (solved->summary.fallback_used) {
    // The inner fallback interpolated in the aligned frame; that is still a
    // valid fill, so keep it but say so.
    out->summary.fallback_used = true;
  }
  return Status::Ok();
}

}  // namespace mend::streaming::solvers
