// Low rank + temporal smoothness (+ optional sparse error): the survey's
// Eq. 23 with the second-order difference prior of Eq. 13 (and, with p < 1,
// the Schatten-p variant of Eq. 28),
//
//   min_{L, E}  lambda ||L||_* + 1/2 ||P_Omega(M - L - E)||_F^2
//               + beta/2 ||D L||_F^2 + tau_E^2/2 #{(f,m) in Omega : E_{f,m} != 0}
//
// in the frame-major layout (rows are frames, so the survey's X D^T is D X
// here); D is the F x F second difference with repeated borders (Eq. 13 with
// h = 1: rows [-1 1], [1 -2 1], ..., [1 -1]); E_{f,m} is the 3-vector of
// marker m at frame f, so the l1 term of Eq. 23 is taken per marker-frame
// (a spike or a swapped label corrupts all three coordinates at once); the
// survey's l1 term is used in its l0 form (hard threshold, see the E-step),
// which takes an outlier out whole instead of shrinking it. With
// tau_E = infinity (E off) this is "Eq. 23 without E"; the equality
// constraint M = X + E of Eq. 23 is relaxed to the quadratic data term, the
// usual penalized form, which also absorbs measurement noise.
//
// The nuclear norm acts on L - 1 mu^T with a free, unpenalized column mean mu
// (mocap sits on a large mean pose; D annihilates constants, so mu does not
// meet the smoothness term). Solved by ADMM (survey Sec. 8.3, Alg. 3) with
// the split L - 1 mu^T = Z and scaled dual U:
//   L  <- (H + beta D^T D + rho I)^-1 (H (M - E) + rho (Z + 1 mu^T - U))
//         per column; H = diag(observed), so per marker one pentadiagonal SPD
//         system, factored once (banded Cholesky, O(F)) and reused
//   mu <- column mean of (L - Z + U)
//   Z  <- D_{lambda/rho}(L - 1 mu^T + U)                           Eq. 40
//   E  <- hard_{tau_E}(P_Omega(M - L))  (per marker-frame 3-vector, kept
//         whole when its norm exceeds tau_E, else 0: the l0 form of the
//         l1 term, whose soft shrinkage would leave tau_E of every spike to
//         bend the model; tau_E optionally scaled per marker by its median
//         residual)
//   U  <- U + L - 1 mu^T - Z
// along a short decreasing lambda path (warm-started), lambda_K =
// lambda_min_ratio * sigma_1(centred interpolated window).
// Stops when the primal residual ||L - Z|| and the change of Z are both below
// tolerance * ||M||.
// Cost per iteration: one spectral map (spectral.h) + O(F * 3M) for the
// banded solves.
#ifndef MEND_STREAMING_SOLVERS_SMOOTH_LOW_RANK_H_
#define MEND_STREAMING_SOLVERS_SMOOTH_LOW_RANK_H_

#include <limits>
#include <memory>

#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct SmoothLowRankOptions {
  double smoothness = 2.0;         // beta (dimensionless; data term weight is 1) (>= 0)
  // tau_E in mm: residuals of an observed marker larger than this are
  // treated as sparse error. Infinity = no E (pure smooth low rank).
  double outlier_threshold_mm = std::numeric_limits<double>::infinity();
  // > 0: the threshold of marker m is max(tau_E, factor * 1.4826 * median_f
  // ||residual_{f,m}||), re-estimated every iteration, so a marker the model
  // fits loosely (a fast hand) needs a larger jump to count as an outlier.
  double outlier_mad_factor = 0.0;
  double rho = 1.0;                // ADMM penalty (> 0)
  int path_steps = 5;              // lambdas on the path (>= 1)
  // Schatten exponent of the low-rank term: 1 = nuclear norm (Eq. 23); < 1
  // replaces the Z-step's soft threshold by GST (schatten_p.h, Sec. 5.2),
  // the Schatten-p + smoothness model of Eq. 28 (without its bone term; add
  // bones=1). Default 0.5: on cut long gaps in HDM 6.8 mm against 16.3 mm
  // for p = 1, on 85_02 160 against 166 mm.
  double p = 0.5;
  double lambda_min_ratio = 2e-3;  // last lambda / sigma_1 (in (0, 1))
  int max_iterations = 400;        // total ADMM iterations (>= 1)
  double tolerance = 1e-4;         // relative primal residual and change (> 0)
  Status Validate() const;
};

struct SmoothLowRankResult {
  Eigen::MatrixXd completed;   // F x 3M: L + mean everywhere (observed entries NOT restored)
  Mask outliers;               // F x M: observed marker-frames with E != 0 (empty if E off)
  int iterations = 0;
  double final_residual = 0.0;
  int rank = 0;
  bool converged = false;
};

// The engine (shared with robust.h).
SmoothLowRankResult SolveSmoothLowRank(const Eigen::MatrixXd& x, const Mask& observed, const Eigen::MatrixXd& initial,
                                       const SmoothLowRankOptions& options);

class SmoothLowRankSolver final : public WindowSolver {
 public:
  explicit SmoothLowRankSolver(SmoothLowRankOptions options) : options_(options) {}
  std::string name() const override { return "smooth_low_rank"; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  SmoothLowRankOptions options_;
};

// Parameters: smoothness, p, rho, path_steps, lambda_min_ratio, max_iterations,
// tolerance (E is off; see robust.h for Eq. 23 with E).
Result<std::unique_ptr<WindowSolver>> MakeSmoothLowRankSolver(const SolverParams& params);

// Solves (H + beta D^T D + rho I) y = b for one column, H = diag(h) (0/1).
// Exposed for tests. Returns false if the system is not positive definite.
class SmoothnessSystem {
 public:
  SmoothnessSystem(const Eigen::VectorXd& h, double beta, double rho);
  bool ok() const { return ok_; }
  // In-place solve for several right-hand sides (columns).
  void Solve(Eigen::Ref<Eigen::MatrixXd> b) const;

 private:
  // Banded Cholesky factor: L(i,i), L(i,i-1), L(i,i-2).
  Eigen::VectorXd d0_, d1_, d2_;
  bool ok_ = true;
};

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_SMOOTH_LOW_RANK_H_
