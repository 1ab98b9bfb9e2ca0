#include "streaming/solvers/trajectory.h"

#include <algorithm>

namespace mend::streaming::solvers {

Status TrajectoryOptions::Validate() const {
  if (segment_frames < 2) return Status::InvalidArgument("trajectory_frames must be >= 2");
  if (stride_frames < 0 || stride_frames > segment_frames) {
    return Status::InvalidArgument("trajectory stride must be in [1, trajectory_frames] (0 = half)");
  }
  return Status::Ok();
}

TrajectoryLayout MakeTrajectoryLayout(int frames, int markers, const TrajectoryOptions& o) {
  TrajectoryLayout l;
  l.frames = frames;
  l.markers = markers;
  l.segment = o.segment_frames;
  l.stride = o.stride_frames > 0 ? o.stride_frames : std::max(1, o.segment_frames / 2);
  // Segments start at 0, stride, ... until one reaches the last frame.
  l.segments = frames <= l.segment ? 1 : 1 + (frames - l.segment + l.stride - 1) / l.stride;
  return l;
}

Eigen::MatrixXd ToTrajectories(const Eigen::MatrixXd& x, const TrajectoryLayout& l) {
  Eigen::MatrixXd t = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(l.segments) * l.markers, 3 * l.segment);
  for (int s = 0; s < l.segments; ++s) {
    const int start = s * l.stride;
    for (int m = 0; m < l.markers; ++m) {
      for (int k = 0; k < l.segment && start + k < l.frames; ++k) {
        t.block(s * l.markers + m, 3 * k, 1, 3) = x.block(start + k, 3 * m, 1, 3);
      }
    }
  }
  return t;
}

Mask ToTrajectoryMask(const Mask& observed, const TrajectoryLayout& l) {
  Mask t = Mask::Constant(static_cast<Eigen::Index>(l.segments) * l.markers, l.segment, false);
  for (int s = 0; s < l.segments; ++s) {
    const int start = s * l.stride;
    for (int m = 0; m < l.markers; ++m) {
      for (int k = 0; k < l.segment && start + k < l.frames; ++k) t(s * l.markers + m, k) = observed(start + k, m);
    }
  }
  return t;
}

Eigen::MatrixXd FromTrajectories(const Eigen::MatrixXd& t, const TrajectoryLayout& l) {
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(l.frames, 3 * l.markers);
  Eigen::VectorXd count = Eigen::VectorXd::Zero(l.frames);
  for (int s = 0; s < l.segments; ++s) {
    const int start = s * l.stride;
    for (int k = 0; k < l.segment && start + k < l.frames; ++k) {
      count(start + k) += 1;
      for (int m = 0; m < l.markers; ++m) x.block(start + k, 3 * m, 1, 3) += t.block(s * l.markers + m, 3 * k, 1, 3);
    }
  }
  for (int f = 0; f < l.frames; ++f) {
    if (count(f) > 0) x.row(f) /= count(f);
  }
  return x;
}

Status TrajectorySolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const TrajectoryLayout layout = MakeTrajectoryLayout(problem.frame_count(), problem.marker_count(), options_);
  // Unobserved values are unspecified: zero them before rearranging.
  Eigen::MatrixXd clean = Eigen::MatrixXd::Zero(problem.positions_mm.rows(), problem.positions_mm.cols());
  RestoreObserved(problem.positions_mm, problem.observed, &clean);
  // Each marker relative to its own observed mean: otherwise the rows carry
  // the markers' offsets (metres) and every lambda scaled to sigma_1 is far
  // too coarse for the motion (millimetres).
  Eigen::RowVectorXd marker_mean = Eigen::RowVectorXd::Zero(clean.cols());
  for (int m = 0; m < problem.marker_count(); ++m) {
    const double n = static_cast<double>(problem.observed.col(m).count());
    if (n == 0) continue;
    for (int f = 0; f < problem.frame_count(); ++f) {
      if (problem.observed(f, m)) marker_mean.segment(3 * m, 3) += clean.block(f, 3 * m, 1, 3) / n;
    }
  }
  clean.rowwise() -= marker_mean;
  const Eigen::MatrixXd t = ToTrajectories(clean, layout);
  const Mask t_mask = ToTrajectoryMask(problem.observed, layout);
  WindowProblem inner(t, t_mask);  // no skeleton: rows are not frames any more
  WarmStart warm;
  if (problem.warm_start != nullptr && problem.warm_start->completed_mm.size() != 0) {
    warm.completed_mm = ToTrajectories(problem.warm_start->completed_mm.rowwise() - marker_mean, layout);
    inner.warm_start = &warm;
  }
  Result<WindowSolution> solved = inner_->Solve(inner);
  if (!solved.ok()) return solved.status();
  out->summary = solved->summary;
  out->summary.overridden = Mask();
  out->completed_mm = FromTrajectories(solved->completed_mm, layout).rowwise() + marker_mean;
  out->summary.notes += (out->summary.notes.empty() ? "" : "; ") + std::string("trajectory: l ") +
                        std::to_string(layout.segment) + ", stride " + std::to_string(layout.stride);
  return Status::Ok();
}

}  // namespace mend::streaming::solvers
