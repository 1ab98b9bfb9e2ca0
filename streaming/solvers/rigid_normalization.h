// Rigid normalization: a decorator that solves any window solver's problem in
// a body-fixed frame of reference (survey Sec. 3.2: a turning or travelling
// body is only low rank once its frames share one reference frame).
//
// For each frame f with visible markers V_f, a rigid transform T_f maps the
// visible markers onto a reference shape R (3 x M) by weighted Kabsch
// (streaming/rigid.h FitRigid):
//   T_f = argmin_{R,t} sum_{m in V_f} w_m |R x_{f,m} + t - R_m|^2
// Reference and weights are refined a few passes:
//   R_m  = mean over frames of the aligned positions T_f(x_{f,m}) (observed only)
//   w_m  = 1 / (var_m + c^2),  var_m = mean squared deviation of marker m from
//          R_m after alignment, c = weight_floor_mm
// so markers that move rigidly with the body (trunk, head) dominate the fit.
// Markers with gaps in the window get weight x gappy_weight (default 0) when
// at least 3 markers are seen throughout, so every frame is fitted on the same
// markers and a marker leaving the view cannot move the frame of reference. The first reference
// is the frame with the most visible markers (gaps filled by interpolation).
// Frames with fewer than 3 visible markers (or a degenerate fit) take the
// rotation of the nearest well-fitted frame and fit only the translation.
// The inner solver sees the aligned window (and an aligned warm start); its
// completion is mapped back with T_f^-1. Observed entries come back bit for
// bit through WindowSolver::Solve.
//
// Cost: passes x F Kabsch fits (3x3 SVDs) + one inner solve; negligible next
// to the inner solve.
// Summary: the inner summary, with "rigid: k passes, rms residual r mm" in notes.
#ifndef MEND_STREAMING_SOLVERS_RIGID_NORMALIZATION_H_
#define MEND_STREAMING_SOLVERS_RIGID_NORMALIZATION_H_

#include <memory>
#include <vector>

#include "streaming/rigid.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct RigidNormalizationOptions {
  int passes = 3;                // reference refinement passes (>= 1)
  double weight_floor_mm = 10.0; // c above: keeps weights finite for rigid markers (> 0)
  bool weighted = true;          // false: plain Kabsch with unit weights
  // Weight multiplier for markers with gaps in the window, applied when at
  // least 3 markers are seen in every frame: the fit then uses the same
  // markers in every frame, so a marker leaving the view does not move the
  // frame of reference (a jump the low-rank model would have to explain).
  double gappy_weight = 0.0;     // in [0, 1]
  Status Validate() const;
};

// Per-frame transforms aligning the visible markers of each frame onto the
// refined reference (exposed for tests and for other decorators).
struct RigidAlignment {
  std::vector<RigidTransform> frame_to_reference;  // F transforms
  Eigen::Matrix3Xd reference;                      // 3 x M
  Eigen::VectorXd weights;                         // M
  double rms_residual_mm = 0.0;                    // observed markers, last pass
};
// `prior_weights` (M, optional) multiply the variance-based weights: the local
// solvers use them to align on a body part.
RigidAlignment AlignWindow(const Eigen::MatrixXd& x_mm, const Mask& observed,
                           const RigidNormalizationOptions& options,
                           const Eigen::VectorXd& prior_weights = Eigen::VectorXd());

// Applies T_f (inverse = false) or T_f^-1 (inverse = true) to every marker of
// every frame of `x` (F x 3M).
Eigen::MatrixXd TransformWindow(const Eigen::MatrixXd& x, const std::vector<RigidTransform>& transforms,
                                bool inverse);

class RigidNormalizedSolver final : public WindowSolver {
 public:
  RigidNormalizedSolver(std::unique_ptr<WindowSolver> inner, RigidNormalizationOptions options)
      : inner_(std::move(inner)), options_(options) {}
  std::string name() const override { return "rigid+" + inner_->name(); }
  bool may_override_observed() const override { return inner_->may_override_observed(); }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  std::unique_ptr<WindowSolver> inner_;
  RigidNormalizationOptions options_;
};

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_RIGID_NORMALIZATION_H_
