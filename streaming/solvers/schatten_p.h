// Schatten-p and weighted Schatten-p completion (survey Sec. 5.2, 5.2.2) by
// generalized singular value thresholding (GST, Zuo et al. 2013):
//
//   min_{mu, L}  1/2 ||P_Omega(X - 1 mu^T - L)||_F^2 + lambda sum_i w_i sigma_i(L)^p,  0 < p <= 1
//
// The proximal map of the penalty acts on each singular value separately
// (spectral.h GeneralizedSoftThreshold): sigma_i -> argmin_x 1/2 (x - sigma_i)^2
// + lambda w_i x^p. It shrinks large singular values much less than the
// nuclear norm (p = 1, soft-impute) does, which reduces the bias of the
// completed low-rank part. Solved on the same decreasing path as soft-impute
// (proximal_path.h), a majorize-minimize iteration that decreases the
// objective for fixed weights and reaches a stationary point (p < 1 is
// nonconvex: the path from a large lambda is what keeps it out of poor local
// minima).
//
// lambda on the path is given in threshold units: at each step the p-penalty
// weight is set so that GST zeroes exactly the singular values a soft
// threshold at lambda would (GST threshold
//   tau_p(l) = (2 l (1-p))^(1/(2-p)) + l p (2 l (1-p))^((p-1)/(2-p)) = c_p l^(1/(2-p))
// so l = (lambda / c_p)^(2-p)), which makes the lambda path comparable across p.
//
// Weighted (Sec. 5.2.2): w_i = sigma_1 / (sigma_i + eps sigma_1), from the
// singular values of the previous iterate (reweighting): the largest
// singular values get weight ~1, the tail up to 1/eps, so the model keeps
// its leading components and suppresses the tail harder.
// Summary: as soft_impute. Cost: as soft_impute plus a few pow() per singular value.
#ifndef MEND_STREAMING_SOLVERS_SCHATTEN_P_H_
#define MEND_STREAMING_SOLVERS_SCHATTEN_P_H_

#include <memory>

#include "streaming/solvers/proximal_path.h"
#include "streaming/solvers/registry.h"
#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

struct SchattenPOptions {
  double p = 0.5;                // Schatten exponent, in (0, 1]
  bool weighted = false;         // weighted Schatten-p (Sec. 5.2.2)
  double weight_epsilon = 0.05;  // eps in the weights (> 0)
  int gst_iterations = 10;       // fixed-point steps of GST (>= 1)
  ProximalPathOptions path;      // as soft_impute
  Status Validate() const;
};

class SchattenPSolver final : public WindowSolver {
 public:
  explicit SchattenPSolver(SchattenPOptions options) : options_(options) {}
  std::string name() const override { return options_.weighted ? "weighted_schatten_p" : "schatten_p"; }

 protected:
  Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const override;

 private:
  SchattenPOptions options_;
};

// Parameters: p, weight_epsilon, gst_iterations and the path keys of soft_impute.
Result<std::unique_ptr<WindowSolver>> MakeSchattenPSolver(const SolverParams& params);
Result<std::unique_ptr<WindowSolver>> MakeWeightedSchattenPSolver(const SolverParams& params);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_SCHATTEN_P_H_
