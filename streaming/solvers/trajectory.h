// Trajectory-based representation (survey Sec. 3.2, after Eq. 3): the window
// is re-arranged so that each row is one marker's trajectory over a segment
// of l frames, and any window solver completes that matrix instead.
//
// Survey: M_l = [t_1, ..., t_k] with t_i = [x_j .. x_{j+l-1}, y_j .., z_j ..]^T
// the segment of one joint from frame j to j+l-1. Here (rows are samples in
// the library's convention) the rearranged window has one row per
// (segment s, marker m) and 3l columns: frame offset k of the segment is a
// "marker" of the inner problem, so the inner mask is
//   inner_observed(s * M + m, k) = observed(j_s + k, m)
// and the coordinate order x y z per offset only permutes columns (rank is
// unchanged). Segments start every `stride` frames (stride <= l); a frame
// covered by several segments gets the mean of their estimates; frames past
// the end are padding (missing). Short-time correlations between markers'
// trajectories become low-rank structure (repeated movement patterns), which
// helps short gaps; a gap longer than l leaves whole rows unobserved, which
// no row-space model can fill better than its mean, so use l >= the gaps
// expected, or the frame representation for long gaps.
// Each marker is first taken relative to its observed mean (added back
// after), so the rows describe motion, not where the markers sit.
// Warm starts are rearranged the same way. Cost: the inner solve on an
// (M * F / stride) x 3l matrix.
#ifndef MEND_STREAMING_SOLVERS_TRAJECTORY_H_
#define MEND_STREAMING_SOLVERS_TRAJECTORY_H_

#include <memory>

#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct TrajectoryOptions {
  int segment_frames = 30;  // l (>= 2)
  int stride_frames = 0;    // 0 = l / 2; in [1, l]
  Status Validate() const;
};

// The rearrangement (exposed for tests): x (F x 3M) -> rows (segments x M) x 3l.
struct TrajectoryLayout {
  int frames = 0, markers = 0, segment = 0, stride = 0, segments = 0;
};
TrajectoryLayout MakeTrajectoryLayout(int frames, int markers, const TrajectoryOptions& options);
Eigen::MatrixXd ToTrajectories(const Eigen::MatrixXd& x, const TrajectoryLayout& layout);
Mask ToTrajectoryMask(const Mask& observed, const TrajectoryLayout& layout);
// Back to F x 3M, averaging frames covered by several segments.
Eigen::MatrixXd FromTrajectories(const Eigen::MatrixXd& t, const TrajectoryLayout& layout);

class TrajectorySolver final : public WindowSolver {
 public:
  TrajectorySolver(std::unique_ptr<WindowSolver> inner, TrajectoryOptions options)
      : inner_(std::move(inner)), options_(options) {}
  std::string name() const override { return "trajectory+" + inner_->name(); }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  std::unique_ptr<WindowSolver> inner_;
  TrajectoryOptions options_;
};

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_TRAJECTORY_H_
