// PCA filler baseline ("pca"): the marker-intercorrelation method of
// Gloersen & Federolf 2016 (PLoS ONE 11(3): e0152616, "Predicting missing
// marker trajectories in human motion data using marker intercorrelations",
// the MATLAB function PredictMissingMarkers), building on Federolf 2013. The
// survey reviews it as "weighted PCA" (Sec. 2.4.1). Written from the method's
// description; the steps, in this implementation's words:
//
//  1. Moving reference. r(f) = mean position of the markers observed in every
//     frame of the window; it is subtracted from every marker and added back
//     at the end (a coordinate system that travels with the subject).
//  2. Marker distances d(i, j) = mean over frames where both are seen of
//     |p_i - p_j| (mm).
//  3. Strategy R2 (default; each marker with gaps reconstructed on its own).
//     For gap marker i, markers are dropped if they have gaps themselves AND
//     are either distal (d(i, j) > distal_threshold * mean_j d(i, j)) or
//     missing in a frame where i is missing. The training frames are those
//     where every kept marker (i included) is seen; the targets are i's gap
//     frames.
//     Strategy R1: all gap markers at once, training on the frames where every
//     marker is seen, weights from the distance to the nearest gap marker.
//  4. Weighting and normalisation. Over the training frames every kept
//     coordinate is centred (mean mu) and divided by its standard deviation s
//     (population, 1 when 0), then multiplied by the weight of its marker,
//         w_j = exp(-d(i, j)^2 / (2 sigma^2)),  w_i = missing_marker_weight,
//     so the principal components describe the body near the gap and the
//     missing marker itself barely shapes them.
//  5. Two PCAs: N (training frames) gives components V; N0 (the same with the
//     gap marker's coordinates zeroed) gives V0. The number of components k is
//     the larger of the two counts needed for the cumulative sum of singular
//     values to reach min_cumulative_sv of their total.
//  6. Reconstruction (Federolf 2013, Eq. 1): a target frame x0 (gap
//     coordinates zero, same centring and weighting) is expressed in the
//     zero-filled basis, carried into the full basis, and mapped back:
//         x_hat = x0 V0_k T V_k^T,   T = V_k^T V0_k  (the original's T),
//     then the gap coordinates are un-weighted, de-normalised (x = mu + x_hat s / w)
//     and the moving reference is added back. With the small missing-marker
//     weight the two bases are nearly aligned and T is nearly a signed
//     identity; where they are not, the literal score map T' = V0_k^T V_k is
//     what one would write, but it measured worse on the shared recordings
//     (HDM05, 10 seeds: burst 58.5 vs 40.8 mm, edge 6.1 vs 4.1 mm), so the
//     original's choice is kept.
//
// Nothing temporal is used: a frame is reconstructed from the other markers in
// that frame only, so long gaps cost no more than short ones, but a marker can
// only be filled in frames where its correlated neighbours are seen.
//
// Failure modes (never an exception, never NaN):
//   * No marker is seen in every frame: the moving reference is undefined, as
//     in the original ("no complete marker"). Solve falls back to linear
//     interpolation, termination kNumericalFailure, and the notes say why.
//   * A gap marker with fewer than 2 training frames (no complete frame for its
//     marker set) cannot be reconstructed: it is filled by linear interpolation
//     and named in the notes; when that happens to every gap marker the whole
//     solve falls back as above with the message "no complete frame".
//
// Cost per gap marker: O(n d^2 + d^3) with n training frames and d = 3 *
// kept markers (two d x d symmetric eigendecompositions); memory O(n d).
#ifndef MEND_STREAMING_SOLVERS_PCA_FILLER_H_
#define MEND_STREAMING_SOLVERS_PCA_FILLER_H_

#include <memory>
#include <string>

#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct PcaFillerOptions {
  enum class Strategy { kR1, kR2 };
  Strategy strategy = Strategy::kR2;   // param strategy=r1|r2 (the original's default is R2)
  double weight_scale_mm = 200.0;      // sigma of the distance weights (original default 200 mm)
  double missing_marker_weight = 0.02; // weight of the gap marker itself (original default)
  double distal_threshold = 0.5;       // R2: relative distance beyond which gap markers are dropped
  double min_cumulative_sv = 0.99;     // share of the singular-value sum kept (original default)
  int min_training_frames = 2;         // fewer and the marker is not reconstructed

  // OK, or InvalidArgument naming the bad field.
  Status Validate() const;
};

class PcaFillerSolver final : public WindowSolver {
 public:
  explicit PcaFillerSolver(const PcaFillerOptions& options) : options_(options) {}
  std::string name() const override { return "pca"; }
  const PcaFillerOptions& options() const { return options_; }

 protected:
  // Summary: termination kConverged, iterations = markers reconstructed,
  // rank = the largest k used, notes = markers left to interpolation.
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  PcaFillerOptions options_;
};

// Registry factory. Parameters: strategy=r1|r2, sigma_mm, mm_weight,
// distal_threshold, min_cum_sv, min_training_frames.
Result<std::unique_ptr<WindowSolver>> MakePcaFillerSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_PCA_FILLER_H_
