// Local low-rank completion: the missing markers are filled group by group,
// each group from a low-rank model of its own body part, found from the data.
// This is the locality of the hierarchical / partitioned methods (survey
// Eqs. 24-25, Sec. 6.5: solve per body part, combine) and of the
// distance-weighted PCA filler of Gloersen & Federolf, in the nuclear-norm
// framework of Eq. 21.
//
// For a group T of target markers (markers with gaps, grouped by rigidity):
//   s_j  = min_{t in T} std_f |x_{f,j} - x_{f,t}|     over co-observed frames
//   w_j  = 1 / (1 + (s_j / rigidity_scale_mm)^2)     (w_t = 1 for targets)
// so markers on the same segment as the targets weigh ~1 and markers across
// several joints ~0. The markers with w_j >= min_weight (at least
// min_markers of them, best first) form the sub-window, which is
//   1. rigidly aligned on the body part (rigid_normalization.h AlignWindow
//      with prior weights w, fitted on the markers seen throughout the
//      window; or, with align_on_partners, on the rigid partners only,
//      a_j = 1 / (1 + (s_j / align_scale_mm)^4), at least 3 of them),
//   2. scaled column-wise by w (so the low-rank fit is accurate where it
//      matters: near the targets),
//   3. completed by the soft-impute path (proximal_path.h):
//        min 1/2 ||P_Omega(W (X_S - 1 mu^T - L))||^2 + lambda ||L||_*,
//   4. unscaled and mapped back; the targets' gaps are taken from it.
// A rank-r matrix stays rank r under column scaling, so for exactly low-rank
// data this changes nothing; for real motion (not exactly low rank) it
// decides which structure the truncated spectrum keeps: the local one.
//
// Groups: the targets are clustered into at most max_groups groups by
// farthest-point seeding on the distance-std matrix, each target joining the
// seed it is most rigidly linked to. Cost: groups x (one soft-impute path on
// the sub-window); with 8 groups of ~12 markers about the cost of one global
// solve, since the per-iteration cost grows with the square of the width.
// Summary: iterations summed over groups, converged when every group
// converged, rank = the largest group rank, notes "g groups, widths ...".
#ifndef MEND_STREAMING_SOLVERS_LOCAL_LOW_RANK_H_
#define MEND_STREAMING_SOLVERS_LOCAL_LOW_RANK_H_

#include <memory>
#include <vector>

#include "streaming/solvers/proximal_path.h"
#include "streaming/solvers/registry.h"
#include "streaming/solvers/rigid_normalization.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct LocalLowRankOptions {
  int max_groups = 8;                // target groups solved separately (>= 1)
  double rigidity_scale_mm = 20.0;   // distance std at which a neighbour weighs 1/2 (> 0)
  // Frame of reference of a sub-window: false (default) = Kabsch with the
  // weights w on the markers seen throughout the window (the fit never
  // depends on which markers a frame shows; on HDM and 85_02 this is the
  // more accurate choice, since skin-mounted "rigid" partners are not rigid
  // and three or four of them give a noisier frame than many weighted ones);
  // true = only the rigid partners a_j (exact for truly rigid segments).
  bool align_on_partners = false;
  double align_scale_mm = 10.0;      // a_j scale when align_on_partners (> 0)
  double min_weight = 0.05;          // neighbours below this weight are left out (in [0, 1))
  int min_markers = 8;               // sub-window keeps at least this many markers (>= 3)
  bool local_rigid = true;           // align each sub-window on its body part
  double p = 0.5;                    // Schatten exponent of the penalty (1 = nuclear norm; < 1: GST, schatten_p.h)
  RigidNormalizationOptions rigid;   // for the local alignment
  ProximalPathOptions path;          // inner soft-impute path
  Status Validate() const;
};

class LocalLowRankSolver final : public WindowSolver {
 public:
  explicit LocalLowRankSolver(LocalLowRankOptions options) : options_(options) {}
  std::string name() const override { return "local_low_rank"; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  LocalLowRankOptions options_;
};

// Parameters: max_groups, rigidity_scale_mm, align_scale_mm, min_weight, min_markers,
// local_rigid, and the path keys of soft_impute.
Result<std::unique_ptr<WindowSolver>> MakeLocalLowRankSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_LOCAL_LOW_RANK_H_
