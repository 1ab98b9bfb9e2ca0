// GapBridgeSolver: continuity at the ends of every gap for any window solver,
// by correcting the solver's fill with its own error next to the gap.
//
// A low-rank (or tensor, or local) model of a window is not exact where a
// marker is seen: the shrinkage of Eq. 21/40 biases it, and the model of a
// body that is only approximately low rank misses a few millimetres of each
// marker's own motion. The fill of a gap then starts and ends with a jump
// (the `jump` column of `mend eval`), and a short gap, whose neighbours in
// time say almost everything, is filled worse than by a spline (flicker).
// The survey's remedy is a temporal prior (Sec. 3.2, 4.2); this decorator is
// the simplest one that keeps the model's shape inside the gap:
//
//   1. for each gap [a, b] of marker j, the k observed frames on each side
//      (a-k..a-1 and b+1..b+k) are held out as well (so the inner solver
//      predicts them from everything else, as it predicts the gap);
//   2. the inner solver fills the widened gaps: Z;
//   3. the residuals e_f = x_f - Z_f at the held-out frames are known; their
//      means r_L (left) and r_R (right), placed at the mean frame of each side,
//      are interpolated linearly across the gap (held when only one side
//      exists: a gap at a window edge), faded with the distance to the nearer
//      end (decay_frames), and the gap is filled with Z + r(f).
//
// Within a gap the fill is thus the model's motion plus a linear drift that
// matches the observations on both sides: for a 1-frame gap nearly the
// linear interpolation of the neighbours, for a long gap the model. It is
// the offline counterpart of the session's residual bridging (session.h).
// Held-out frames are restored to their observed values on output.
//
// 4. (fuse_spline, on by default) Where a gap has observations on both sides,
//    the corrected fill B is fused with a cubic spline S through the marker's
//    own observations, by inverse-variance weights measured per gap:
//      fill = (B / e_B^2 + S / e_S^2) / (1 / e_B^2 + 1 / e_S^2),
//    e_S^2: mean squared 3D miss of the same spline on synthetic gaps of the
//      same length cut into the marker's observed runs nearest the gap (up to
//      8 cuts; the spline is local: the observed frames within 3 gap lengths
//      plus 30 of the cut);
//    e_B^2: the variance of the model's held-out residuals around their side
//      means, pooled over the marker's gaps: the frame-to-frame part of the
//      model's error that a linear correction cannot remove.
//    A gap of a few frames, which its neighbours in time pin down, thus leans
//    on the spline (flicker), a long one on the model, whose error does not
//    grow with the gap as the spline's does. Without a measurable e_S (no
//    observed run long enough) or e_B, the gap keeps B.
//
// Holding out costs the inner model some data. A frame keeps at least
// min_visible markers, and a marker at least keep_fraction of its observed
// frames; gap sides that would break either are not held out (the gap is then
// corrected from the other side, or not at all).
#ifndef MEND_STREAMING_SOLVERS_GAP_BRIDGE_H_
#define MEND_STREAMING_SOLVERS_GAP_BRIDGE_H_

#include <memory>

#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct GapBridgeOptions {
  int side_frames = 2;         // k: observed frames held out on each side of a gap (>= 1)
  double keep_fraction = 0.5;  // a marker keeps at least this share of its observed frames
  int min_visible = 4;         // a frame keeps at least this many visible markers
  // The drift fades with the distance d (frames) to the nearer gap end as
  // exp(-d / decay_frames): a short gap gets the full linear drift, the middle
  // of a long gap the model alone (an offset at a gap end says little about
  // the marker a second later). 0 = no fading.
  double decay_frames = 30.0;
  bool fuse_spline = true;  // step 4 (param bridge_fuse)
  Status Validate() const;
};

class GapBridgeSolver final : public WindowSolver {
 public:
  GapBridgeSolver(std::unique_ptr<WindowSolver> inner, GapBridgeOptions options)
      : inner_(std::move(inner)), options_(options) {}
  std::string name() const override { return "bridge+" + inner_->name(); }
  // The correction assumes observed entries are the truth.
  bool may_override_observed() const override { return inner_->may_override_observed(); }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  std::unique_ptr<WindowSolver> inner_;
  GapBridgeOptions options_;
};

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_GAP_BRIDGE_H_
