#include "streaming/solvers/gap_bridge.h"

#include <algorithm>
#include <utility>
#include <cmath>
#include <cstdio>
#include <vector>

#include "streaming/solvers/spline_interpolation.h"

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

// Cubic spline (not-a-knot) of marker m through its observed frames in
// [lo, hi] except `skip0..skip1`, evaluated at frames first..last into *fill
// (rows first..last, 3 columns). False with fewer than 2 knots on the span or
// when first..last is not between knots.
bool LocalSpline(const Eigen::MatrixXd& x, const Mask& observed, int m, int lo, int hi, int skip0, int skip1, int first,
                 int last, Eigen::MatrixX3d* fill) {
  const int frames = static_cast<int>(x.rows());
  lo = std::max(0, lo);
  hi = std::min(frames - 1, hi);
  std::vector<int> knots;
  for (int f = lo; f <= hi; ++f)
    if (observed(f, m) && (f < skip0 || f > skip1)) knots.push_back(f);
  if (knots.size() < 2 || knots.front() >= first || knots.back() <= last) return false;
  const int t0 = knots.front();
  Eigen::VectorXd t(static_cast<Eigen::Index>(knots.size()));
  Eigen::MatrixXd y(static_cast<Eigen::Index>(knots.size()), 3);
  for (size_t i = 0; i < knots.size(); ++i) {
    t(static_cast<Eigen::Index>(i)) = knots[i] - t0;
    y.row(static_cast<Eigen::Index>(i)) = x.block<1, 3>(knots[i], 3 * m);
  }
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(knots.back() - t0 + 1, 3);
  SplineFillBetweenKnots(t, y, SplineOptions::EndCondition::kNotAKnot, &out);
  fill->resize(last - first + 1, 3);
  for (int f = first; f <= last; ++f) fill->row(f - first) = out.row(f - t0);
  return true;
}

// Mean squared 3D miss of LocalSpline on up to 8 synthetic gaps of `length`
// frames cut into marker m's observed runs nearest to frames first..last;
// negative when no run is long enough.
double SplineBacktest(const Eigen::MatrixXd& x, const Mask& observed, int m, int first, int last, int length,
                      int span) {
  const int frames = static_cast<int>(x.rows());
  // Observed runs, by distance from the gap.
  std::vector<std::pair<int, int>> runs;
  for (int f = 0; f < frames;) {
    if (!observed(f, m)) {
      ++f;
      continue;
    }
    const int s = f;
    while (f < frames && observed(f, m)) ++f;
    runs.push_back({s, f - 1});
  }
  auto distance = [&](const std::pair<int, int>& r) {
    return r.second < first ? first - r.second : (r.first > last ? r.first - last : 0);
  };
  std::stable_sort(runs.begin(), runs.end(),
                   [&](const auto& a, const auto& b) { return distance(a) < distance(b); });
  constexpr int kCuts = 8;
  double sum = 0;
  int cuts = 0;
  Eigen::MatrixX3d fill;
  for (const auto& [s, e] : runs) {
    // Cuts c..c+length-1 strictly inside the run, one observed frame kept on
    // each side, spaced by length + 2, starting at the end facing the gap.
    const int lo = s + 1, hi = e - length;  // range of c
    if (hi < lo) continue;
    const bool from_end = e < first;
    for (int i = 0; cuts < kCuts; ++i) {
      const int c = from_end ? hi - i * (length + 2) : lo + i * (length + 2);
      if (c < lo || c > hi) break;
      if (!LocalSpline(x, observed, m, c - span, c + length - 1 + span, c, c + length - 1, c, c + length - 1, &fill))
        continue;
      double miss = 0;
      for (int f = c; f < c + length; ++f) miss += (fill.row(f - c) - x.block<1, 3>(f, 3 * m)).squaredNorm();
      sum += miss / length;
      ++cuts;
    }
    if (cuts >= kCuts) break;
  }
  return cuts ? sum / cuts : -1.0;
}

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
  // 4. Fusion with the spline, gap by gap (see the header).
  int fused = 0;
  if (options_.fuse_spline) {
    // e_B^2 per marker: the mean squared residual of the model at its
    // held-out frames (what the model misses next to a gap, before the
    // correction; pooled over the marker's gap sides, over all markers when
    // the marker has none). The correction removes its offset, not its
    // variation inside the gap, so this is deliberately the raw miss.
    Eigen::VectorXd ss = Eigen::VectorXd::Zero(markers), count = Eigen::VectorXd::Zero(markers);
    auto add_side = [&](int m, int f0, int f1) {
      for (int f = f0; f <= f1; ++f) {
        ss(m) += (x.block<1, 3>(f, 3 * m) - z.block<1, 3>(f, 3 * m)).squaredNorm();
        count(m) += 1;
      }
    };
    for (const Gap& g : gaps) {
      add_side(g.marker, g.left0, g.left1);
      add_side(g.marker, g.right0, g.right1);
    }
    const double pooled = count.sum() > 0 ? ss.sum() / count.sum() : -1.0;
    Eigen::MatrixX3d spline;
    for (const Gap& g : gaps) {
      if (g.first == 0 || g.last == frames - 1) continue;  // a spline would hold a value here
      const double var_b = count(g.marker) > 0 ? ss(g.marker) / count(g.marker) : pooled;
      if (!(var_b >= 0)) continue;
      const int length = g.last - g.first + 1;
      const int span = 3 * length + 30;
      const double var_s = SplineBacktest(x, observed, g.marker, g.first, g.last, length, span);
      if (!(var_s >= 0)) continue;
      if (!LocalSpline(x, observed, g.marker, g.first - span, g.last + span, g.first, g.last, g.first, g.last,
                       &spline))
        continue;
      const double wb = 1.0 / (var_b + 1e-6), ws = 1.0 / (var_s + 1e-6);
      for (int f = g.first; f <= g.last; ++f) {
        auto b = out->completed_mm.block<1, 3>(f, 3 * g.marker);
        b = (wb * b + ws * spline.row(f - g.first)) / (wb + ws);
      }
      ++fused;
    }
  }
  RestoreObserved(x, observed, &out->completed_mm);
  char note[128];
  std::snprintf(note, sizeof note, "bridge: %d of %zu gaps corrected from their ends, %d fused with a spline", bridged,
                gaps.size(), fused);
  out->summary.notes += (out->summary.notes.empty() ? "" : "; ") + std::string(note);
  return Status::Ok();
}

}  // namespace mend::streaming::solvers
