#include "streaming/solvers/truncated_nuclear.h"

#include <algorithm>
#include <cmath>

#include "streaming/solvers/soft_impute.h"
#include "streaming/solvers/spectral.h"

namespace mend::streaming::solvers {

Status TruncatedNuclearOptions::Validate() const {
  if (rank < 0) return Status::InvalidArgument("rank must be >= 0 (0 = from energy)");
  if (!(energy > 0) || energy >= 1) return Status::InvalidArgument("energy must be in (0, 1)");
  if (outer_iterations < 1) return Status::InvalidArgument("outer_iterations must be >= 1");
  if (max_inner_iterations < 1) return Status::InvalidArgument("max_inner_iterations must be >= 1");
  if (!(threshold_ratio > 0)) return Status::InvalidArgument("threshold_ratio must be > 0");
  if (!(tolerance > 0)) return Status::InvalidArgument("tolerance must be > 0");
  return Status::Ok();
}

Status TruncatedNuclearSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const Eigen::MatrixXd& x = problem.positions_mm;
  const Eigen::MatrixXd w = CoordinateWeights(problem.observed);
  const Eigen::MatrixXd unobserved = Eigen::MatrixXd::Ones(x.rows(), x.cols()) - w;
  Eigen::MatrixXd current = InitialFill(problem);  // observed entries = x
  const Eigen::Index k = std::min(x.rows(), x.cols());

  // r from the energy of the starting fill.
  int r = options_.rank;
  double sigma1 = 0;
  {
    const Eigen::MatrixXd centred = current.rowwise() - current.colwise().mean();
    const Eigen::VectorXd s = GramSvd(centred).singular_values;
    sigma1 = s.size() ? s(0) : 0.0;
    if (r == 0) {
      const double total = s.squaredNorm();
      double acc = 0;
      r = 0;
      while (r < s.size() && acc < options_.energy * total) acc += s(r) * s(r), ++r;
    }
    r = std::clamp<int>(r, 1, static_cast<int>(std::max<Eigen::Index>(1, k - 1)));
  }
  if (!(sigma1 > 0)) {
    out->completed_mm = current;
    out->summary.termination = Termination::kConverged;
    return Status::Ok();
  }
  const double threshold = options_.threshold_ratio * sigma1;  // 1/beta
  const double beta = 1.0 / threshold;
  const SpectralMap soft = [threshold](double s, int) { return std::max(s - threshold, 0.0); };

  int total = 0;
  double change = 0;
  bool inner_converged = false;
  int outer = 0;
  for (outer = 0; outer < options_.outer_iterations; ++outer) {
    const Eigen::RowVectorXd mean = current.colwise().mean();
    const Eigen::MatrixXd m = w.cwiseProduct(x.rowwise() - mean);
    const double m_norm = std::max((current.rowwise() - mean).norm(), 1e-300);
    // A^T B from the leading r singular vectors of the current completion.
    ThinSvd svd = GramSvd(current.rowwise() - mean, true);
    const Eigen::MatrixXd atb = svd.u.leftCols(r) * svd.v.leftCols(r).transpose();
    Eigen::MatrixXd wv = current.rowwise() - mean;  // W
    Eigen::MatrixXd xv = wv;                        // X
    Eigen::MatrixXd y = Eigen::MatrixXd::Zero(x.rows(), x.cols());
    inner_converged = false;
    for (int it = 0; it < options_.max_inner_iterations; ++it) {
      Eigen::MatrixXd x_next = ApplySpectralMap(wv - y / beta, soft);
      wv = x_next + (atb + y) / beta;
      wv = m + unobserved.cwiseProduct(wv);  // W_Omega = M_Omega
      y += beta * (x_next - wv);
      change = (x_next - xv).norm() / m_norm;
      xv = std::move(x_next);
      ++total;
      if (!std::isfinite(change)) {
        out->summary.termination = Termination::kDiverged;
        out->completed_mm = current;
        out->summary.iterations = total;
        return Status::Ok();
      }
      if (change < options_.tolerance) {
        inner_converged = true;
        break;
      }
    }
    Eigen::MatrixXd next = wv.rowwise() + mean;
    const double outer_change = (next - current).norm() / m_norm;
    current = std::move(next);
    if (outer_change < options_.tolerance) {
      ++outer;
      break;
    }
  }
  out->completed_mm = std::move(current);
  out->summary.iterations = total;
  out->summary.final_residual = change;
  out->summary.rank = r;
  out->summary.termination = inner_converged ? Termination::kConverged : Termination::kMaxIterations;
  out->summary.notes = "r " + std::to_string(r) + ", " + std::to_string(outer) + " outer steps";
  return Status::Ok();
}

Result<std::unique_ptr<WindowSolver>> MakeTruncatedNuclearSolver(const SolverParams& params) {
  TruncatedNuclearOptions o;
  ParamReader reader("truncated_nuclear", params);
  reader.Read("rank", &o.rank);
  reader.Read("energy", &o.energy);
  reader.Read("outer_iterations", &o.outer_iterations);
  reader.Read("max_inner_iterations", &o.max_inner_iterations);
  reader.Read("threshold_ratio", &o.threshold_ratio);
  reader.Read("tolerance", &o.tolerance);
  if (Status s = reader.Finish(); !s.ok()) return s;
  if (Status s = o.Validate(); !s.ok()) return Status::InvalidArgument("truncated_nuclear: " + s.message());
  return std::unique_ptr<WindowSolver>(new TruncatedNuclearSolver(o));
}

}  // namespace mend::streaming::solvers
