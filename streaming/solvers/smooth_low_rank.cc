#include "streaming/solvers/smooth_low_rank.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "streaming/solvers/soft_impute.h"
#include "streaming/solvers/spectral.h"

namespace mend::streaming::solvers {

Status SmoothLowRankOptions::Validate() const {
  if (!(smoothness >= 0) || !std::isfinite(smoothness)) return Status::InvalidArgument("smoothness must be >= 0");
  if (!(outlier_threshold_mm > 0)) return Status::InvalidArgument("outlier_threshold_mm must be > 0");
  if (!(rho > 0) || !std::isfinite(rho)) return Status::InvalidArgument("rho must be > 0");
  if (!(outlier_mad_factor >= 0)) return Status::InvalidArgument("outlier_mad_factor must be >= 0");
  if (path_steps < 1) return Status::InvalidArgument("path_steps must be >= 1");
  if (!(p > 0) || p > 1) return Status::InvalidArgument("p must be in (0, 1]");
  if (!(lambda_min_ratio > 0) || lambda_min_ratio >= 1) {
    return Status::InvalidArgument("lambda_min_ratio must be in (0, 1)");
  }
  if (max_iterations < 1) return Status::InvalidArgument("max_iterations must be >= 1");
  if (!(tolerance > 0)) return Status::InvalidArgument("tolerance must be > 0");
  return Status::Ok();
}

SmoothnessSystem::SmoothnessSystem(const Eigen::VectorXd& h, double beta, double rho) {
  const Eigen::Index n = h.size();
  // Band of A = H + beta D^T D + rho I: a0 = diagonal, a1(i) = A(i, i-1), a2(i) = A(i, i-2).
  Eigen::VectorXd a0 = h.array() + rho;
  Eigen::VectorXd a1 = Eigen::VectorXd::Zero(n), a2 = Eigen::VectorXd::Zero(n);
  if (n >= 3 && beta > 0) {
    auto add_row = [&](Eigen::Index c0, const double* coef, int len) {
      // A += beta * r r^T for the sparse row r with entries coef at c0 .. c0+len-1.
      for (int p = 0; p < len; ++p) {
        for (int q = 0; q <= p; ++q) {
          const Eigen::Index i = c0 + p, j = c0 + q;
          const double v = beta * coef[p] * coef[q];
          if (i == j) a0(i) += v; else if (i - j == 1) a1(i) += v; else a2(i) += v;
        }
      }
    };
    const double first[2] = {-1.0, 1.0};
    const double middle[3] = {1.0, -2.0, 1.0};
    const double last[2] = {1.0, -1.0};
    add_row(0, first, 2);
    for (Eigen::Index k = 1; k + 1 < n; ++k) add_row(k - 1, middle, 3);
    add_row(n - 2, last, 2);
  }
  d0_.resize(n);
  d1_ = Eigen::VectorXd::Zero(n);
  d2_ = Eigen::VectorXd::Zero(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (i >= 2) d2_(i) = a2(i) / d0_(i - 2);
    if (i >= 1) d1_(i) = (a1(i) - (i >= 2 ? d2_(i) * d1_(i - 1) : 0.0)) / d0_(i - 1);
    const double diag = a0(i) - d1_(i) * d1_(i) - d2_(i) * d2_(i);
    if (!(diag > 0)) {
      ok_ = false;
      d0_(i) = 1.0;
      continue;
    }
    d0_(i) = std::sqrt(diag);
  }
}

void SmoothnessSystem::Solve(Eigen::Ref<Eigen::MatrixXd> b) const {
  const Eigen::Index n = d0_.size();
  for (Eigen::Index c = 0; c < b.cols(); ++c) {
    for (Eigen::Index i = 0; i < n; ++i) {
      double v = b(i, c);
      if (i >= 1) v -= d1_(i) * b(i - 1, c);
      if (i >= 2) v -= d2_(i) * b(i - 2, c);
      b(i, c) = v / d0_(i);
    }
    for (Eigen::Index i = n - 1; i >= 0; --i) {
      double v = b(i, c);
      if (i + 1 < n) v -= d1_(i + 1) * b(i + 1, c);
      if (i + 2 < n) v -= d2_(i + 2) * b(i + 2, c);
      b(i, c) = v / d0_(i);
    }
  }
}

SmoothLowRankResult SolveSmoothLowRank(const Eigen::MatrixXd& x, const Mask& observed, const Eigen::MatrixXd& initial,
                                       const SmoothLowRankOptions& o) {
  SmoothLowRankResult r;
  const Eigen::Index frames = x.rows();
  const Eigen::Index markers = observed.cols();
  const Eigen::MatrixXd w = CoordinateWeights(observed);
  // Observations (zero off Omega), not centred: the column mean is a free
  // variable of the split L - 1 mu^T = Z, so it is not penalized.
  const Eigen::MatrixXd m = w.cwiseProduct(x);
  Eigen::MatrixXd start = initial;
  RestoreObserved(x, observed, &start);
  Eigen::RowVectorXd mean = start.colwise().mean();
  const Eigen::MatrixXd centred_start = start.rowwise() - mean;
  const double m_norm = std::max(centred_start.norm(), 1e-300);
  const double sigma1 = GramSvd(centred_start).singular_values(0);
  const bool use_e = std::isfinite(o.outlier_threshold_mm);

  std::vector<SmoothnessSystem> systems;
  systems.reserve(markers);
  for (Eigen::Index k = 0; k < markers; ++k) systems.emplace_back(w.col(3 * k), o.smoothness, o.rho);

  Eigen::MatrixXd l = start, z = centred_start, u = Eigen::MatrixXd::Zero(frames, x.cols());
  Eigen::MatrixXd e = Eigen::MatrixXd::Zero(frames, x.cols());
  const double lambda_last = o.lambda_min_ratio * sigma1;
  int total = 0;
  bool converged = false;
  for (int step = 0; step < o.path_steps && total < o.max_iterations; ++step) {
    const double t = o.path_steps == 1 ? 1.0 : double(step) / double(o.path_steps - 1);
    const double lambda = sigma1 * std::pow(lambda_last / sigma1, t);
    const double threshold = lambda / o.rho;
    const double p = o.p;
    const double penalty = p >= 1.0 ? threshold : std::pow(threshold / SchattenThresholdConstant(p), 2.0 - p);
    const SpectralMap soft = [threshold, penalty, p](double s, int) {
      return p >= 1.0 ? std::max(s - threshold, 0.0) : GeneralizedSoftThreshold(s, penalty, p);
    };
    const bool last_step = step == o.path_steps - 1;
    const int cap = last_step ? o.max_iterations - total
                              : std::min(o.max_iterations - total, std::max(20, o.max_iterations / (2 * o.path_steps)));
    converged = false;
    for (int it = 0; it < cap; ++it) {
      // L-step: per marker, three columns share the system.
      Eigen::MatrixXd rhs = w.cwiseProduct(m - e) + o.rho * ((z - u).rowwise() + mean);
      for (Eigen::Index k = 0; k < markers; ++k) systems[k].Solve(rhs.middleCols(3 * k, 3));
      l = std::move(rhs);
      // mean-step, then Z-step.
      mean = (l - z + u).colwise().mean();
      int rank = 0;
      Eigen::MatrixXd z_next = ApplySpectralMap((l + u).rowwise() - mean, soft, nullptr, &rank);
      // E-step: group shrinkage of the observed residual.
      if (use_e) {
        const Eigen::MatrixXd resid = m - w.cwiseProduct(l);
        std::vector<double> norms;
        for (Eigen::Index k = 0; k < markers; ++k) {
          double threshold = o.outlier_threshold_mm;
          if (o.outlier_mad_factor > 0) {
            // Robust scale of this marker's residuals: the median residual
            // norm (1.4826 makes it a standard deviation for Gaussian noise).
            norms.clear();
            for (Eigen::Index f = 0; f < frames; ++f) {
              if (observed(f, k)) norms.push_back(resid.block(f, 3 * k, 1, 3).norm());
            }
            if (!norms.empty()) {
              std::nth_element(norms.begin(), norms.begin() + norms.size() / 2, norms.end());
              threshold = std::max(threshold, o.outlier_mad_factor * 1.4826 * norms[norms.size() / 2]);
            }
          }
          for (Eigen::Index f = 0; f < frames; ++f) {
            if (!observed(f, k)) continue;
            const Eigen::RowVector3d v = resid.block(f, 3 * k, 1, 3);
            const double n = v.norm();
            // Hard threshold: an outlier is taken out whole, so its last
            // tau_E mm do not bend the model into the neighbouring frames
            // (the soft threshold of the l1 prox leaves exactly that).
            e.block(f, 3 * k, 1, 3) = n > threshold ? v : Eigen::RowVector3d::Zero();
          }
        }
      }
      Eigen::MatrixXd gap = (l.rowwise() - mean) - z_next;
      const double primal = gap.norm() / m_norm;
      const double change = (z_next - z).norm() / m_norm;
      z = std::move(z_next);
      u += gap;
      ++total;
      r.rank = rank;
      r.final_residual = std::max(primal, change);
      if (!std::isfinite(r.final_residual)) {
        r.completed = Eigen::MatrixXd::Constant(frames, x.cols(), std::nan(""));
        r.iterations = total;
        return r;
      }
      if (primal < o.tolerance && change < o.tolerance) {
        converged = true;
        break;
      }
    }
  }
  // The smooth estimate L (not Z): it carries the smoothness prior into the gaps.
  r.completed = std::move(l);
  r.iterations = total;
  r.converged = converged;
  if (use_e) {
    r.outliers = Mask::Constant(frames, markers, false);
    for (Eigen::Index k = 0; k < markers; ++k) {
      for (Eigen::Index f = 0; f < frames; ++f) {
        if (observed(f, k) && e.block(f, 3 * k, 1, 3).squaredNorm() > 0) r.outliers(f, k) = true;
      }
    }
  }
  return r;
}

Status SmoothLowRankSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  SmoothLowRankResult r = SolveSmoothLowRank(problem.positions_mm, problem.observed, InitialFill(problem), options_);
  out->completed_mm = std::move(r.completed);
  out->summary.iterations = r.iterations;
  out->summary.final_residual = r.final_residual;
  out->summary.rank = r.rank;
  out->summary.termination = r.converged ? Termination::kConverged : Termination::kMaxIterations;
  return Status::Ok();
}

Result<std::unique_ptr<WindowSolver>> MakeSmoothLowRankSolver(const SolverParams& params) {
  SmoothLowRankOptions o;
  ParamReader reader("smooth_low_rank", params);
  reader.Read("smoothness", &o.smoothness);
  reader.Read("p", &o.p);
  reader.Read("rho", &o.rho);
  reader.Read("path_steps", &o.path_steps);
  reader.Read("lambda_min_ratio", &o.lambda_min_ratio);
  reader.Read("max_iterations", &o.max_iterations);
  reader.Read("tolerance", &o.tolerance);
  if (Status s = reader.Finish(); !s.ok()) return s;
  if (Status s = o.Validate(); !s.ok()) return Status::InvalidArgument("smooth_low_rank: " + s.message());
  return std::unique_ptr<WindowSolver>(new SmoothLowRankSolver(o));
}

}  // namespace mend::streaming::solvers
