// The proximal-gradient completion engine shared by soft-impute and the
// Schatten-p solvers: a regularization path from a large lambda down, each
// step warm-started from the previous one (Mazumder, Hastie & Tibshirani 2010,
// "soft-impute"; survey Sec. 8.2 for the SVT building block).
//
// Problem, for each lambda on the path lambda_1 > ... > lambda_K:
//   min_{mu, L}  1/2 || P_Omega(X - 1 mu^T - L) ||_F^2 + lambda R(L)
// where mu is a free column mean (not penalized; mocap coordinates sit on a
// large mean pose that is not "low rank" information) and R a spectral penalty
// whose proximal map is `shrink` (soft threshold for the nuclear norm, GST for
// Schatten-p). One iteration (a majorize-minimize step with unit step size):
//   F     = P_Omega(X) + P_Omega^perp(Z)          fill the gaps with the model
//   mu    = column mean of F
//   L     = prox_{lambda R}(F - 1 mu^T)            spectral map (spectral.h)
//   Z     = 1 mu^T + L
// until ||Z_k - Z_{k-1}||_F / ||F - 1 mu^T||_F < tolerance. The iterate never
// increases the objective for convex R and converges to a stationary point for
// the Schatten-p family (p < 1).
//
// Acceleration (default on): the gaps are filled from the extrapolated model
// Z_k + beta_k (Z_k - Z_{k-1}), beta_k = (t_k - 1) / t_{k+1} with
// t_{k+1} = (1 + sqrt(1 + 4 t_k^2)) / 2, restarted (t = 1) whenever
// <V_k - Z_{k+1}, Z_{k+1} - Z_k> > 0 (O'Donoghue & Candes 2015). It cuts the
// iteration count 2-4x on mocap windows and never changes the fixed point.
//
// Path: lambda_1 = sigma_1(F_0 - 1 mu^T) (everything shrunk to rank <= 1),
// lambda_K = lambda_min_ratio * lambda_1, geometric in between. With a warm
// start the path starts at lambda_K * warm_path_ratio instead (a previous
// window already sits near the end of the path).
//
// Cost per iteration: one spectral map (spectral.h), O(F n^2).
#ifndef MEND_STREAMING_SOLVERS_PROXIMAL_PATH_H_
#define MEND_STREAMING_SOLVERS_PROXIMAL_PATH_H_

#include <functional>
#include <string>

#include <Eigen/Core>

#include "streaming/solvers/spectral.h"
#include "streaming/solvers/window_solver.h"
#include "streaming/status.h"

namespace mend::streaming::solvers {

struct ProximalPathOptions {
  int path_steps = 6;                // lambdas on the path (>= 1)
  double lambda_min_ratio = 2e-3;    // last lambda / sigma_1 of the centred, interpolated window
  double warm_path_ratio = 8.0;      // with a warm start: first lambda = last lambda * this (>= 1)
  int max_iterations_per_step = 60;  // inner iterations at each lambda but the last
  int max_iterations = 600;          // total cap (the last lambda gets what is left)
  double tolerance = 1e-4;           // relative change (to the centred data) that ends a lambda step
  bool center_columns = true;        // free column mean mu (see above)
  int max_rank = 0;                  // > 0: keep at most this many singular values
  bool accelerate = true;            // Nesterov momentum with adaptive restart (below)
  Status Validate() const;
};

// Given lambda, returns the map applied to the singular values of F - 1 mu^T.
// `previous_singular_values` are those of the last iterate (empty at first),
// for reweighted penalties.
using ShrinkFactory =
    std::function<SpectralMap(double lambda, const Eigen::VectorXd& previous_singular_values)>;

struct ProximalPathResult {
  Eigen::MatrixXd completed;   // F x 3M, observed entries equal to X
  Eigen::RowVectorXd mean;     // column mean of the final model
  int iterations = 0;
  double final_change = 0.0;   // relative change of the last iteration
  double final_lambda = 0.0;
  int rank = 0;
  bool converged = false;      // the last lambda met the tolerance
  bool diverged = false;
};

// Runs the path. `initial` (F x 3M) gives the starting values of the gaps
// (interpolation or a warm start); `warm` says whether to use the short path.
ProximalPathResult RunProximalPath(const Eigen::MatrixXd& x, const Mask& observed, const Eigen::MatrixXd& initial,
                                   bool warm, const ProximalPathOptions& options, const ShrinkFactory& shrink);

// Sets the summary fields from a path result.
void FillSummaryFromPath(const ProximalPathResult& r, SolveSummary* summary);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_PROXIMAL_PATH_H_
