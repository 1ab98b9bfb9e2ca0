// Bone-length constraint as a projection step around any window solver
// (survey Sec. 4.1, Eqs. 9-12; the skeleton-constrained SVT of Eq. 22).
//
// Bones (a, b, d_ab) come from the problem's skeleton (lengths 0 resolved from
// the window's co-observed frames, as the survey prescribes: "the distance d_i
// is computed by averaging the inter-joint distances of bone e_i across all
// frames where both connected joints are observable"), or, when it has none,
// from streaming/skeleton.h EstimateSkeleton (rigid marker pairs).
//
// The decorated solve alternates
//   X <- inner solve (warm-started from the last projection)
//   X <- Pi(X): for every frame, Gauss-Seidel sweeps over the bones with a
//        missing end, moving only missing markers, so that |p_a - p_b| = d_ab
//        (Eq. 12 driven to zero by projection; with `inequality`, only
//        |p_a - p_b| <= d_ab of Eq. 9 is enforced)
// `rounds` times; the result is the last projection. Observed markers never
// move (WindowSolver::Solve restores them anyway).
// Summary: the inner summary (iterations summed over rounds), notes with the
// bone count and the mean bone-length violation before / after projection.
// Cost: rounds x inner solve + rounds x sweeps x F x bones.
#ifndef MEND_STREAMING_SOLVERS_BONE_LENGTH_H_
#define MEND_STREAMING_SOLVERS_BONE_LENGTH_H_

#include <memory>
#include <vector>

#include "streaming/skeleton.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct BoneLengthOptions {
  int rounds = 2;              // inner solve + projection rounds (>= 1)
  int sweeps = 10;             // Gauss-Seidel sweeps per frame and projection (>= 1)
  double step = 1.0;           // fraction of the violation removed per visit, in (0, 1]
  bool inequality = false;     // Eq. 9 (<= d) instead of equality
  SkeletonOptions skeleton;    // for estimating bones when the problem has none
  Status Validate() const;
};

// The projection Pi alone (exposed for tests): moves only markers missing in
// `observed`. Returns the mean |length - d| over (frame, bone) pairs with a
// missing end, after projection.
double ProjectBoneLengths(const std::vector<Bone>& bones, const Mask& observed, const BoneLengthOptions& options,
                          Eigen::MatrixXd* x);

class BoneLengthSolver final : public WindowSolver {
 public:
  BoneLengthSolver(std::unique_ptr<WindowSolver> inner, BoneLengthOptions options)
      : inner_(std::move(inner)), options_(options) {}
  std::string name() const override { return "bones+" + inner_->name(); }
  bool may_override_observed() const override { return inner_->may_override_observed(); }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  std::unique_ptr<WindowSolver> inner_;
  BoneLengthOptions options_;
};

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_BONE_LENGTH_H_
