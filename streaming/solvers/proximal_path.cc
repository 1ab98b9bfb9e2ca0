#include "streaming/solvers/proximal_path.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mend::streaming::solvers {

Status ProximalPathOptions::Validate() const {
  if (path_steps < 1) return Status::InvalidArgument("path_steps must be >= 1");
  if (!(lambda_min_ratio > 0) || lambda_min_ratio >= 1) {
    return Status::InvalidArgument("lambda_min_ratio must be in (0, 1)");
  }
  if (!(warm_path_ratio >= 1)) return Status::InvalidArgument("warm_path_ratio must be >= 1");
  if (max_iterations_per_step < 1) return Status::InvalidArgument("max_iterations_per_step must be >= 1");
  if (max_iterations < 1) return Status::InvalidArgument("max_iterations must be >= 1");
  if (!(tolerance > 0)) return Status::InvalidArgument("tolerance must be > 0");
  if (max_rank < 0) return Status::InvalidArgument("max_rank must be >= 0 (0 = no cap)");
  return Status::Ok();
}

ProximalPathResult RunProximalPath(const Eigen::MatrixXd& x, const Mask& observed, const Eigen::MatrixXd& initial,
                                   bool warm, const ProximalPathOptions& o, const ShrinkFactory& shrink) {
  ProximalPathResult r;
  const Eigen::MatrixXd w = CoordinateWeights(observed);
  const Eigen::Index rows = x.rows();
  // F: the filled window; observed entries always from x.
  Eigen::MatrixXd filled = initial;
  RestoreObserved(x, observed, &filled);
  const double scale = std::max(filled.norm(), 1.0);

  auto column_mean = [&](const Eigen::MatrixXd& m) -> Eigen::RowVectorXd {
    if (!o.center_columns) return Eigen::RowVectorXd::Zero(m.cols());
    return m.colwise().mean();
  };

  Eigen::RowVectorXd mu = column_mean(filled);
  Eigen::VectorXd s0;
  {
    const Eigen::MatrixXd centred = filled.rowwise() - mu;
    s0 = GramSvd(centred).singular_values;
  }
  const double sigma1 = s0.size() ? s0(0) : 0.0;
  if (!(sigma1 > 0)) {
    // Constant window: the column mean is the model.
    r.completed = filled;
    r.mean = mu;
    r.converged = true;
    return r;
  }
  const double lambda_last = o.lambda_min_ratio * sigma1;
  const double lambda_first = warm ? std::min(sigma1, lambda_last * o.warm_path_ratio) : sigma1;
  const int steps = warm ? std::max(1, std::min(o.path_steps, 3)) : o.path_steps;

  Eigen::MatrixXd model = filled;  // Z_k
  Eigen::MatrixXd previous = filled;  // Z_{k-1}
  Eigen::MatrixXd point = filled;  // where the last prox was taken (extrapolated model)
  double momentum_t = 1.0;
  const Eigen::MatrixXd unobserved = Eigen::MatrixXd::Ones(rows, x.cols()) - w;
  Eigen::VectorXd singular_values = s0;
  int total = 0;
  for (int step = 0; step < steps; ++step) {
    const double t = steps == 1 ? 1.0 : double(step) / double(steps - 1);
    const double lambda = lambda_first * std::pow(lambda_last / lambda_first, t);
    const bool last_step = step == steps - 1;
    const int cap = last_step ? std::max(1, o.max_iterations - total) : std::min(o.max_iterations_per_step,
                                                                                 std::max(1, o.max_iterations - total));
    bool step_converged = false;
    for (int it = 0; it < cap; ++it) {
      SpectralMap phi = shrink(lambda, singular_values);
      if (o.max_rank > 0) {
        const int cap_rank = o.max_rank;
        phi = [inner = std::move(phi), cap_rank](double s, int i) { return i < cap_rank ? inner(s, i) : 0.0; };
      }
      mu = column_mean(filled);
      int rank = 0;
      const Eigen::MatrixXd centred = filled.rowwise() - mu;
      Eigen::MatrixXd low_rank = ApplySpectralMap(centred, phi, &singular_values, &rank);
      Eigen::MatrixXd next = low_rank.rowwise() + mu;
      // Relative to the centred data, not the model (which is 0 at the top of the path).
      const double denom = std::max(centred.norm(), 1e-300);
      const double change = (next - model).norm() / denom;
      double beta = 0.0;
      if (o.accelerate) {
        // Nesterov extrapolation with gradient-based adaptive restart
        // (O'Donoghue & Candes 2015): restart when the step turns back on itself.
        const double direction = ((point - next).cwiseProduct(next - model)).sum();
        if (direction > 0) {
          momentum_t = 1.0;
        } else {
          const double t_next = 0.5 * (1.0 + std::sqrt(1.0 + 4.0 * momentum_t * momentum_t));
          beta = (momentum_t - 1.0) / t_next;
          momentum_t = t_next;
        }
      }
      previous = std::move(model);
      model = std::move(next);
      point = beta > 0 ? Eigen::MatrixXd(model + beta * (model - previous)) : model;
      // Fill the gaps with the (extrapolated) model, keep the observations.
      filled = w.cwiseProduct(x) + unobserved.cwiseProduct(point);
      ++total;
      r.rank = rank;
      r.final_change = change;
      r.final_lambda = lambda;
      if (!std::isfinite(change) || model.norm() > 1e6 * scale) {
        r.diverged = true;
        r.iterations = total;
        r.completed = filled;
        r.mean = mu;
        return r;  // the caller falls back
      }
      if (change < o.tolerance) {
        step_converged = true;
        break;
      }
    }
    if (last_step) r.converged = step_converged;
    if (total >= o.max_iterations && !last_step) {
      // Out of budget before the end of the path.
      r.converged = false;
      break;
    }
  }
  r.iterations = total;
  // The output fills the gaps with the model itself, not an extrapolated point.
  r.completed = w.cwiseProduct(x) + unobserved.cwiseProduct(model);
  r.mean = mu;
  return r;
}

void FillSummaryFromPath(const ProximalPathResult& r, SolveSummary* summary) {
  summary->iterations += r.iterations;
  summary->final_residual = r.final_change;
  summary->rank = r.rank;
  summary->termination = r.diverged    ? Termination::kDiverged
                         : r.converged ? Termination::kConverged
                                       : Termination::kMaxIterations;
  summary->converged = r.converged && !r.diverged;
}

}  // namespace mend::streaming::solvers
