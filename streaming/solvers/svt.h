// Singular value thresholding (Cai, Candes & Shen 2010): the survey's
// Algorithm 2 for the nuclear-norm problem of Eq. 21,
//
//   min_X  tau ||X||_* + 1/2 ||X||_F^2   s.t.  P_Omega(X) = P_Omega(M),
//
// by Uzawa iterations on the dual variable Y:
//   X_k = D_tau(Y_{k-1})                        (soft threshold, Eq. 40)
//   Y_k = Y_{k-1} + delta P_Omega(M - X_k)
// stopping when ||P_Omega(X_k - M)||_F / ||P_Omega(M)||_F < tolerance.
// As tau grows the solution tends to the minimum-nuclear-norm completion.
//
// Here M is the window with its observed column means removed (mocap
// coordinates sit on a large mean pose; the Frobenius term would otherwise
// pull the fill toward the origin); the means are added back after.
// Parameters follow the paper's recipe, scaled to the data:
//   tau   = tau_factor * sqrt(F * 3M) * rms(P_Omega(M))      (paper: 5 sqrt(n1 n2) for unit-scale data)
//   delta = step_factor * F * 3M / |Omega|                  (paper: 1.2 / sampling ratio; must stay < 2 / p)
//   Y_0   = k0 delta P_Omega(M) with k0 the smallest integer with
//           ||D_tau(k0 delta P_Omega(M))|| > 0 ("kicking")
// The SVD is the Gram route of spectral.h (exact).
//
// Warm start: WarmStart::completed_mm gives Y_0 = completed - means on all
// entries instead of the kick (the dual iterate then starts near a solution).
// Summary: final_residual = the relative observed residual above; rank = the
// rank of X_k. kDiverged when the residual grows 1e3-fold over its minimum
// (then the fallback fill is returned), kMaxIterations when the cap is hit.
// Cost: iterations x O(F (3M)^2).
#ifndef MEND_STREAMING_SOLVERS_SVT_H_
#define MEND_STREAMING_SOLVERS_SVT_H_

#include <memory>

#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct SvtOptions {
  double tau_factor = 5.0;    // tau = tau_factor * sqrt(F * 3M) * rms of centred observations (> 0)
  double step_factor = 1.2;   // delta = step_factor / sampling ratio (in (0, 2))
  int max_iterations = 500;   // (>= 1)
  double tolerance = 1e-4;    // relative observed residual (> 0)
  Status Validate() const;
};

class SvtSolver final : public WindowSolver {
 public:
  explicit SvtSolver(SvtOptions options) : options_(options) {}
  std::string name() const override { return "svt"; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  SvtOptions options_;
};

// Parameters: tau_factor, step_factor, max_iterations, tolerance.
Result<std::unique_ptr<WindowSolver>> MakeSvtSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_SVT_H_
