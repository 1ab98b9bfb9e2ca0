#include "streaming/solvers/svt.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "streaming/solvers/spectral.h"

namespace mend::streaming::solvers {

Status SvtOptions::Validate() const {
  if (!(tau_factor > 0)) return Status::InvalidArgument("tau_factor must be > 0");
  if (!(step_factor > 0) || step_factor >= 2) return Status::InvalidArgument("step_factor must be in (0, 2)");
  if (max_iterations < 1) return Status::InvalidArgument("max_iterations must be >= 1");
  if (!(tolerance > 0)) return Status::InvalidArgument("tolerance must be > 0");
  return Status::Ok();
}

namespace {

// Column means over observed entries (0 for a never-observed column).
Eigen::RowVectorXd ObservedColumnMean(const Eigen::MatrixXd& x, const Eigen::MatrixXd& w) {
  Eigen::RowVectorXd mean(x.cols());
  for (Eigen::Index c = 0; c < x.cols(); ++c) {
    const double n = w.col(c).sum();
    mean(c) = n > 0 ? w.col(c).cwiseProduct(x.col(c)).sum() / n : 0.0;
  }
  return mean;
}

}  // namespace

Status SvtSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const Eigen::MatrixXd w = CoordinateWeights(problem.observed);
  const Eigen::MatrixXd& x = problem.positions_mm;
  const Eigen::RowVectorXd mean = ObservedColumnMean(x, w);
  // Centred observations, zero off Omega.
  const Eigen::MatrixXd m = w.cwiseProduct(x.rowwise() - mean);
  const double observed_count = w.sum();
  const double total = static_cast<double>(x.size());
  const double m_norm = m.norm();
  if (!(m_norm > 0)) {
    out->completed_mm = InterpolateGaps(x, problem.observed);
    out->summary.termination = Termination::kConverged;
    out->summary.notes = "all observations equal their column means";
    return Status::Ok();
  }
  const double rms = m_norm / std::sqrt(observed_count);
  const double tau = options_.tau_factor * std::sqrt(total) * rms;
  const double delta = options_.step_factor * total / observed_count;
  const SpectralMap soft = [tau](double s, int) { return std::max(s - tau, 0.0); };

  Eigen::MatrixXd y;
  if (problem.warm_start != nullptr && problem.warm_start->completed_mm.size() != 0) {
    y = problem.warm_start->completed_mm.rowwise() - mean;
  } else {
    // Kicking: the first k0 with a nonzero threshold output.
    const double sigma1 = GramSvd(m).singular_values(0);
    const double k0 = std::ceil(tau / (delta * sigma1));
    y = (std::max(k0, 1.0) * delta) * m;
  }
  Eigen::MatrixXd xk = Eigen::MatrixXd::Zero(x.rows(), x.cols());
  double best = std::numeric_limits<double>::infinity();
  double residual = std::numeric_limits<double>::infinity();
  int rank = 0;
  int it = 0;
  bool converged = false;
  bool diverged = false;
  for (it = 1; it <= options_.max_iterations; ++it) {
    xk = ApplySpectralMap(y, soft, nullptr, &rank);
    const Eigen::MatrixXd r = m - w.cwiseProduct(xk);
    residual = r.norm() / m_norm;
    best = std::min(best, residual);
    if (!std::isfinite(residual) || residual > 1e3 * best) {
      diverged = true;
      break;
    }
    if (residual < options_.tolerance) {
      converged = true;
      break;
    }
    y += delta * r;
  }
  out->completed_mm = xk.rowwise() + mean;
  out->summary.iterations = std::min(it, options_.max_iterations);
  out->summary.final_residual = residual;
  out->summary.rank = rank;
  out->summary.termination = diverged    ? Termination::kDiverged
                             : converged ? Termination::kConverged
                                         : Termination::kMaxIterations;
  out->summary.notes = "tau " + std::to_string(tau) + ", delta " + std::to_string(delta);
  return Status::Ok();
}

Result<std::unique_ptr<WindowSolver>> MakeSvtSolver(const SolverParams& params) {
  SvtOptions o;
  ParamReader reader("svt", params);
  reader.Read("tau_factor", &o.tau_factor);
  reader.Read("step_factor", &o.step_factor);
  reader.Read("max_iterations", &o.max_iterations);
  reader.Read("tolerance", &o.tolerance);
  if (Status s = reader.Finish(); !s.ok()) return s;
  if (Status s = o.Validate(); !s.ok()) return Status::InvalidArgument("svt: " + s.message());
  return std::unique_ptr<WindowSolver>(new SvtSolver(o));
}

}  // namespace mend::streaming::solvers
