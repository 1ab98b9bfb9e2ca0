// Tucker tensor completion ("tucker", survey Eq. 36) and its temporal
// nuclear-norm variant ("tucker_tnn", Eq. 37) on the marker tensor
// T in R^{F x M x 3} (Sec. 3.3, marker_tensor.h).
//
// Model: T ~ 1 mu^T + G x_1 A1 x_2 A2 x_3 A3 with core G (R1 x R2 x R3),
// orthonormal factors A1 (F x R1, time), A2 (M x R2, markers), A3 (3 x R3,
// coordinates) and a free per-coordinate offset mu (the centring, a block of
// its own so that an offset plus an exactly low-rank tensor is recovered
// exactly). Problem (36), with (37) adding the temporal nuclear norm:
//   min 1/2 || X - 1 mu^T - [[G; A1, A2, A3]] ||_F^2  [+ lambda || X_(1) ||_*]
//   s.t. P_Omega(X) = P_Omega(T),  A_n^T A_n = I.
// Solved by proximal block coordinate descent (Prox-BCD, survey Alg. 5),
// each sweep visiting the blocks mu, (A1, X), A2, A3, G, X. Orthogonality is
// a gauge, not a restriction (any Tucker model can be rewritten with
// orthonormal factors), so each factor block is an unconstrained least-squares
// fit on the OBSERVED entries followed by A_n = Q R (thin QR) with R moved
// into the core, which leaves the model unchanged and restores A_n^T A_n = I:
//   mu:       mu_j = mean over observed frames of (X - model)_j;
//   (A1, X):  with H = G x_2 A2 x_3 A3 (R1 x 3M) fixed, each frame's row
//             a_f = argmin sum_{j observed} (y_fj - a H_j)^2 + ridge s |a|^2
//                   + rho s |a - a_f,k|^2
//             (the missing entries, free in this block, take the model's
//             values); frames with the same missing markers share one R1 x R1
//             factorisation;
//   A2:       row m by the same kind of fit over the frames where marker m is
//             seen, with Z = G x_1 A1 x_3 A3;
//   A3:       the 3 x R3 coordinate factor over all observed entries, with
//             W = G x_1 A1 x_2 A2;
//   G:        ( Y x_1 A1^T x_2 A2^T x_3 A3^T + rho G_k ) / (1 + rho) on the
//             completed X (the missing entries at the model's values: the
//             EM / majorisation step of the masked fit, exact for
//             orthonormal factors);
//   X:        missing entries = model (+ mu).
// Here s is the block's mean Gram eigenvalue over all frames, so `ridge` is
// relative and a marker or frame seen rarely is shrunk toward the mean
// (ridge = 1e-3 keeps 85_02's long gaps, where one marker can be missing for
// most of the 810 frames, from blowing up; 1e-9 let them reach metres).
// Fitting the factor blocks on the observed entries, rather than on an
// EM-imputed tensor, is what lets 2 s gaps converge in ~100 sweeps.
// For tucker_tnn the X block is followed by one singular value thresholding
// of the centred mode-1 unfolding (survey Sec. 8.2), D_tau(Y_(1)) =
// U max(S - tau, 0) V^T, observed entries put back: an inexact (one proximal
// step) solution of the X subproblem of (37), which has no closed form under
// the constraint. The returned window is that X, so the nuclear norm shrinks
// the fill toward a lower-energy trajectory; the factor blocks, fitted on
// observed entries, see it only through G. lambda is given relative to the
// largest singular value of the start (nuclear_weight), so one value suits
// any window.
//
// Start: missing entries from the warm start's completion or linear
// interpolation; factors from a truncated HOSVD: A2 and A3 from the mode-2 and
// mode-3 Gram matrices of the complete frames (all frames of the interpolated
// start when fewer than max(30, F/10) are complete), A1 from the mode-1
// singular vectors of Y x_2 A2^T x_3 A3^T. Deterministic.
//
// Ranks: given values are used (clamped so that each R_n <= product of the
// other two and <= the mode size); 0 (default for R1 and R2) picks the
// smallest rank whose leading eigenvalues of that mode's Gram (from the same
// frames as the start) hold `energy` of the total (R1 capped at
// max_time_rank). R3 defaults to 3 (no compression of x y z). The defaults
// (energy 0.9999, ridge 1e-3) were chosen on HDM05 and 85_02 with rigid
// normalisation (the registry default): e.g. ranks (49, 27, 3) on HDM05.
//
// Stopping: relative change of the completed window ||X_k - X_{k-1}||_F /
// ||X_k - mu||_F below `tolerance` (kConverged) or max_iterations sweeps
// (kMaxIterations, converged = false, best iterate returned, usable).
// final_residual is that change; objective the final 1/2 ||P_Omega(X -
// model)||^2 (mm^2) [+ lambda ||Y_(1)||_*].
//
// Cost per sweep: O(F 3M R1 + F R1 R2 R3 + F M R2^2 + P R1^3), P distinct
// missing-marker patterns, plus for tucker_tnn a 3M x 3M Gram and its
// eigendecomposition, O(F (3M)^2 + (3M)^3); memory O(F * 3M). On HDM05 (3990
// frames, 41 markers) 0.05-0.12 s per sweep.
#ifndef MEND_STREAMING_SOLVERS_TUCKER_COMPLETION_H_
#define MEND_STREAMING_SOLVERS_TUCKER_COMPLETION_H_

#include <memory>
#include <string>

#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct TuckerOptions {
  int time_rank = 0;        // R1; 0 = automatic
  int marker_rank = 0;      // R2; 0 = automatic
  int coordinate_rank = 3;  // R3, 1..3
  double energy = 0.9999;   // share of each mode's energy for automatic ranks
  int max_time_rank = 60;   // cap of the automatic R1
  double proximal = 0.0;    // rho of Prox-BCD (0 = plain BCD)
  double nuclear_weight = 0.0;  // lambda / sigma_1(start) of Eq. 37; 0 = Eq. 36
  double ridge = 1e-3;      // Tikhonov weight on the temporal rows, relative to the mean
                            // eigenvalue of the basis Gram (shrinks ill-determined frames)
  int max_iterations = 200;
  double tolerance = 1e-5;  // on the relative change of the completed window

  // OK, or InvalidArgument naming the bad field.
  Status Validate() const;
};

class TuckerCompletionSolver final : public WindowSolver {
 public:
  TuckerCompletionSolver(std::string name, const TuckerOptions& options)
      : name_(std::move(name)), options_(options) {}
  std::string name() const override { return name_; }
  const TuckerOptions& options() const { return options_; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  std::string name_;
  TuckerOptions options_;
};

// Registry factories. Parameters: r1, r2, r3, energy, max_time_rank, rho,
// max_iterations, tolerance; tucker_tnn also lambda (default 0.002).
Result<std::unique_ptr<WindowSolver>> MakeTuckerSolver(const SolverParams& params);
Result<std::unique_ptr<WindowSolver>> MakeTuckerTnnSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_TUCKER_COMPLETION_H_
