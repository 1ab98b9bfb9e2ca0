#include "streaming/solvers/gap_bridge.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

namespace mend::streaming::solvers {

Status GapBridgeOptions::Validate() const {
  if (side_frames < 1) return Status::InvalidArgument("bridge_frames must be >= 1");
  if (!(keep_fraction >= 0) || keep_fraction > 1) return Status::InvalidArgument("bridge_keep must be in [0, 1]");
  if (!(decay_frames >= 0)) return Status::InvalidArgument("bridge_decay_frames must be >= 0 (0 = no decay)");
  if (min_visible < 3) return Status::InvalidArgument("bridge_min_visible must be >= 3");
  return Status::Ok();
}

namespace {

struct Gap {
  int marker, first, last;   // missing frames first..last
  int left0 = 0, left1 = -1;   // held-out frames on the left (left0..left1), empty if left1 < left0
  int right0 = 0, right1 = -1;
};

}  // namespace

Status GapBridgeSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const Mask& observed = problem.observed;
  const int frames = problem.frame_count(), markers = problem.marker_count();
  const int k = options_.side_frames;

  // The gaps, and the observed runs on each side of them.
  std::vector<Gap> gaps;
  for (int m = 0; m < markers; ++m) {
    int f = 0;
    while (f < frames) {
      if (observed(f, m)) {
        ++f;
        continue;
      }
      Gap g;
      g.marker = m;
      g.first = f;
      while (f < frames && !observed(f, m)) ++f;
      g.last = f - 1;
      gaps.push_back(g);
    }
  }

  // Hold out what the budgets allow, side by side, in frame order per marker.
  Mask held = observed;
  Eigen::VectorXi visible = Eigen::VectorXi::Zero(frames);
  Eigen::VectorXi seen = Eigen::VectorXi::Zero(markers);
  for (int f = 0; f < frames; ++f)
    for (int m = 0; m < markers; ++m)
      if (observed(f, m)) {
        ++visible(f);
        ++seen(m);
      }
  Eigen::VectorXi removable(markers);
  for (int m = 0; m < markers; ++m)
    removable(m) = seen(m) - static_cast<int>(std::ceil(options_.keep_fraction * seen(m)));
  auto try_hold = [&](int m, int from, int to, int* out0, int* out1) {
    // The observed frames from..to (clamped, still observed in `held`, contiguous from the gap).
    std::vector<int> take;
    for (int f = from; f != to; f += from < to ? 1 : -1) {
      if (f < 0 || f >= frames || !observed(f, m)) break;
      take.push_back(f);
    }
    if (take.empty() || int(take.size()) > removable(m)) return;
    for (int f : take)
      if (visible(f) - 1 < options_.min_visible) return;
    for (int f : take) {
      if (held(f, m)) {  // a frame between two close gaps may serve both sides
        held(f, m) = false;
        --visible(f);
        --removable(m);
      }
    }
    *out0 = *std::min_element(take.begin(), take.end());
    *out1 = *std::max_element(take.begin(), take.end());
  };
  for (Gap& g : gaps) {
    try_hold(g.marker, g.first - 1, g.first - 1 - k, &g.left0, &g.left1);
    try_hold(g.marker, g.last + 1, g.last + 1 + k, &g.right0, &g.right1);
  }

  WindowProblem inner(problem.positions_mm, held);
  inner.skeleton = problem.skeleton;
  inner.warm_start = problem.warm_start;
  Result<WindowSolution> solved = inner_->Solve(inner);
  if (!solved.ok()) return solved.status();
  out->summary = solved->summary;
  Eigen::MatrixXd z = std::move(solved->completed_mm);
  if (solved->summary.fallback_used) {
    out->completed_mm = std::move(z);
    RestoreObserved(problem.positions_mm, observed, &out->completed_mm);
    return Status::Ok();
  }

  // Residuals at the held-out frames; linear drift across each gap.
  const Eigen::MatrixXd& x = problem.positions_mm;
  auto side_mean = [&](int m, int f0, int f1, Eigen::RowVector3d* r, double* at) {
    if (f1 < f0) return false;
    Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
    for (int f = f0; f <= f1; ++f) sum += x.block<1, 3>(f, 3 * m) - z.block<1, 3>(f, 3 * m);
    *r = sum / double(f1 - f0 + 1);
    *at = 0.5 * (f0 + f1);
    return true;
  };
  out->completed_mm = z;
  int bridged = 0;
  for (const Gap& g : gaps) {
    Eigen::RowVector3d rl, rr;
    double tl = 0, tr = 0;
    const bool has_l = side_mean(g.marker, g.left0, g.left1, &rl, &tl);
    const bool has_r = side_mean(g.marker, g.right0, g.right1, &rr, &tr);
    if (!has_l && !has_r) continue;
    ++bridged;
    for (int f = g.first; f <= g.last; ++f) {
      Eigen::RowVector3d r;
      double distance = 0;  // frames to the nearer corrected end
      if (has_l && has_r) {
        const double u = std::clamp((f - tl) / (tr - tl), 0.0, 1.0);
        r = (1.0 - u) * rl + u * rr;
        distance = std::min(f - tl, tr - f);
      } else {
        r = has_l ? rl : rr;
        distance = has_l ? f - tl : tr - f;
      }
      if (options_.decay_frames > 0) r *= std::exp(-std::max(0.0, distance) / options_.decay_frames);
      out->completed_mm.block<1, 3>(f, 3 * g.marker) += r;
    }
  }
  RestoreObserved(x, observed, &out->completed_mm);
  char note[96];
  std::snprintf(note, sizeof note, "bridge: %d of %zu gaps corrected from their ends", bridged, gaps.size());
  out->summary.notes += (out->summary.notes.empty() ? "" : "; ") + std::string(note);
  return Status::Ok();
}

}  // namespace mend::streaming::solvers
