#include "streaming/solvers/cp_completion.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "streaming/solvers/marker_tensor.h"

namespace mend::streaming::solvers {

namespace {

// K[3m + c, r] = B(m, r) C(c, r): the Khatri-Rao product matching the column
// order of the mode-1 unfolding.
Eigen::MatrixXd KhatriRao(const Eigen::MatrixXd& b, const Eigen::MatrixXd& c) {
  const Eigen::Index m = b.rows();
  Eigen::MatrixXd k(3 * m, b.cols());
  for (Eigen::Index i = 0; i < m; ++i) {
    for (int d = 0; d < 3; ++d) k.row(3 * i + d) = b.row(i).cwiseProduct(c.row(d));
  }
  return k;
}

// The temporal block of smooth CP: minimises over A (F x R)
//   sum_f |W_f (y_f - a_f K^T)|^2 + alpha sum_f |a_{f+1} - a_f|^2 + ridge |A|^2,
// whose normal equations are
//   a_f (G - C_f) + alpha (L A)_f = rhs_f,
// with G the full-frame Gram (ridge included), C_f the Gram of frame f's
// missing columns and L = D^T D the first-difference Laplacian. Solved by
// conjugate gradients preconditioned with the complete-frame system
// G (x) I + alpha L (x) I, which the eigenvectors of G split into R
// tridiagonal solves: O(F R^2) per CG step, warm started from `a0`.
Eigen::MatrixXd SmoothTemporalBlock(const Eigen::MatrixXd& rhs, const Eigen::MatrixXd& gram,
                                    const std::vector<MissingPattern>& patterns,
                                    const std::vector<Eigen::MatrixXd>& corrections, double alpha,
                                    const Eigen::MatrixXd& a0) {
  const Eigen::Index frames = rhs.rows();
  const Eigen::Index r = rhs.cols();
  auto laplacian = [&](const Eigen::MatrixXd& v) {
    Eigen::MatrixXd out = Eigen::MatrixXd::Zero(frames, r);
    if (frames > 1) {
      const Eigen::MatrixXd d = v.bottomRows(frames - 1) - v.topRows(frames - 1);
      out.bottomRows(frames - 1) += d;
      out.topRows(frames - 1) -= d;
    }
    return out;
  };
  auto apply = [&](const Eigen::MatrixXd& v) {
    Eigen::MatrixXd out = v * gram + alpha * laplacian(v);
    for (size_t p = 0; p < patterns.size(); ++p) {
      for (int f : patterns[p].frames) out.row(f).noalias() -= v.row(f) * corrections[p];
    }
    return out;
  };
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);
  const Eigen::MatrixXd& q = eig.eigenvectors();
  auto precondition = [&](const Eigen::MatrixXd& v) {
    Eigen::MatrixXd t = v * q;
    for (Eigen::Index k = 0; k < r; ++k) {
      // (alpha L + lambda_k I) z = t_k by the Thomas algorithm.
      const double lambda = std::max(eig.eigenvalues()(k), 1e-300);
      Eigen::VectorXd diag(frames), rhs_k = t.col(k);
      for (Eigen::Index f = 0; f < frames; ++f) {
        diag(f) = lambda + alpha * ((f > 0 ? 1.0 : 0.0) + (f + 1 < frames ? 1.0 : 0.0));
      }
      for (Eigen::Index f = 1; f < frames; ++f) {
        const double w = -alpha / diag(f - 1);
        diag(f) -= w * -alpha;
        rhs_k(f) -= w * rhs_k(f - 1);
      }
      t(frames - 1, k) = rhs_k(frames - 1) / diag(frames - 1);
      for (Eigen::Index f = frames - 2; f >= 0; --f) t(f, k) = (rhs_k(f) + alpha * t(f + 1, k)) / diag(f);
    }
    return Eigen::MatrixXd(t * q.transpose());
  };
  Eigen::MatrixXd a = a0;
  Eigen::MatrixXd res = rhs - apply(a);
  Eigen::MatrixXd z = precondition(res);
  Eigen::MatrixXd dir = z;
  double rz = res.cwiseProduct(z).sum();
  const double target = 1e-8 * std::max(rhs.norm(), 1e-300);
  for (int it = 0; it < 200 && res.norm() > target; ++it) {
    const Eigen::MatrixXd ad = apply(dir);
    const double step = rz / std::max(dir.cwiseProduct(ad).sum(), 1e-300);
    a += step * dir;
    res -= step * ad;
    z = precondition(res);
    const double rz_next = res.cwiseProduct(z).sum();
    dir = z + (rz_next / std::max(rz, 1e-300)) * dir;
    rz = rz_next;
  }
  return a;
}

void NormalizeColumns(Eigen::MatrixXd* factor, Eigen::MatrixXd* carrier) {
  for (Eigen::Index r = 0; r < factor->cols(); ++r) {
    const double n = factor->col(r).norm();
    if (n > 1e-300) {
      factor->col(r) /= n;
      carrier->col(r) *= n;
    } else {
      factor->col(r).setZero();
      (*factor)(r % factor->rows(), r) = 1.0;
      carrier->col(r).setZero();
    }
  }
}

}  // namespace

Status CpOptions::Validate() const {
  if (rank < 0) return Status::InvalidArgument("cp: rank must be >= 0 (0 = automatic)");
  if (max_rank < 1) return Status::InvalidArgument("cp: max_rank must be >= 1");
  if (!(energy > 0 && energy <= 1)) return Status::InvalidArgument("cp: energy must be in (0, 1]");
  if (!(smoothness >= 0) || !std::isfinite(smoothness)) return Status::InvalidArgument("cp: alpha (smoothness) must be >= 0");
  if (!(ridge >= 0) || !std::isfinite(ridge)) return Status::InvalidArgument("cp: ridge must be >= 0");
  if (max_iterations < 1) return Status::InvalidArgument("cp: max_iterations must be >= 1");
  if (!(tolerance > 0) || !std::isfinite(tolerance)) return Status::InvalidArgument("cp: tolerance must be > 0");
  return Status::Ok();
}

Status CpCompletionSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const Eigen::Index frames = problem.frame_count();
  const Eigen::Index markers = problem.marker_count();
  FilledWindow w = FillForStart(problem);
  Eigen::MatrixXd& x = w.x_mm;

  // Rank.
  Eigen::RowVectorXd mean = x.colwise().mean();
  const Eigen::MatrixXd gram = SpatialGram(x, problem.observed);
  int rank = options_.rank;
  if (rank == 0) {
    Eigen::VectorXd ev;
    LeadingEigenvectors(gram, 0, &ev);
    rank = std::clamp(RankForEnergy(ev, options_.energy, static_cast<int>(ev.size())), 3, options_.max_rank);
  }

  // Deterministic start: B and C from the leading eigenvectors of the mode-2
  // and mode-3 Gram matrices of the centred start (a truncated HOSVD), seeded
  // uniform columns where those run out; A from the first least-squares update.
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(frames, rank);
  Eigen::MatrixXd b = SeededUniform(markers, rank, options_.seed);
  Eigen::MatrixXd c = SeededUniform(3, rank, options_.seed + 1);
  {
    const Eigen::MatrixXd lb = LeadingEigenvectors(MarkerGram(gram), std::min<Eigen::Index>(rank, markers));
    const Eigen::MatrixXd lc = LeadingEigenvectors(CoordinateGram(gram), std::min(rank, 3));
    b.leftCols(lb.cols()) = lb;
    c.leftCols(lc.cols()) = lc;
    Eigen::MatrixXd ones = Eigen::MatrixXd::Ones(1, rank);
    NormalizeColumns(&b, &ones);
    NormalizeColumns(&c, &ones);
  }

  const bool smooth = options_.smoothness > 0;
  const std::vector<MissingPattern> patterns = GroupFramesByMissing(problem.observed);
  const std::vector<std::vector<int>> missing = MissingFramesPerMarker(problem.observed);
  const Eigen::MatrixXd& obs = w.observed;
  const Eigen::MatrixXd start = x;

  Eigen::MatrixXd model = Eigen::MatrixXd::Zero(frames, 3 * markers);
  Eigen::MatrixXd previous;
  std::vector<Eigen::MatrixXd> seen_gram(markers);  // A_obs(m)^T A_obs(m)
  double change = 0;
  int it = 0;
  bool converged = false;
  for (it = 1; it <= options_.max_iterations; ++it) {
    previous = x;
    // Offset block: the observed-entry mean of what the CP part does not explain.
    mean = MaskedColumnMean(x - model, obs);
    const Eigen::MatrixXd ym = (x.rowwise() - mean).cwiseProduct(obs);
    // A block: each frame's temporal row by least squares on its observed
    // entries (jointly with the missing entries, which then take the model's
    // values); for smooth_cp one block-tridiagonal solve couples the frames.
    Eigen::MatrixXd k = KhatriRao(b, c);
    const Eigen::MatrixXd basis = k.transpose();  // R x 3M
    if (!smooth) {
      a = MaskedRowLeastSquares(ym, problem.observed, patterns, basis, options_.ridge);
    } else {
      Eigen::MatrixXd full = basis * basis.transpose();
      const double ridge = options_.ridge * std::max(full.trace() / rank, 1e-300);
      std::vector<Eigen::MatrixXd> corrections;
      corrections.reserve(patterns.size());
      for (const MissingPattern& p : patterns) corrections.push_back(full - PatternGram(full, basis, p.missing_markers));
      full.diagonal().array() += ridge;
      a = SmoothTemporalBlock(ym * k, full, patterns, corrections, options_.smoothness, a);
    }
    // B block: marker m's row by least squares on the frames where it is seen,
    //   (A_obs^T A_obs * C^T C) b_m = sum_c c_c * (Y_obs^T A)(3m + c).
    const Eigen::MatrixXd p = ym.transpose() * a;  // 3M x R, observed entries only
    const Eigen::MatrixXd ata = a.transpose() * a;
    const Eigen::MatrixXd ctc = c.transpose() * c;
    const double scale_b = ata.cwiseProduct(ctc).trace() / rank;
    for (Eigen::Index m = 0; m < markers; ++m) {
      seen_gram[m] = ata;
      for (int f : missing[m]) seen_gram[m].noalias() -= a.row(f).transpose() * a.row(f);
      const Eigen::VectorXd rhs = (c.row(0).cwiseProduct(p.row(3 * m)) + c.row(1).cwiseProduct(p.row(3 * m + 1)) +
                                   c.row(2).cwiseProduct(p.row(3 * m + 2)))
                                      .transpose();
      b.row(m) = SolveProx(seen_gram[m].cwiseProduct(ctc), rhs, b.row(m).transpose(), scale_b, options_.ridge, 0.0).transpose();
    }
    // C block: (sum_m A_obs(m)^T A_obs(m) * b_m b_m^T) c_d = sum_m b_m * (Y_obs^T A)(3m + d).
    Eigen::MatrixXd gc = Eigen::MatrixXd::Zero(rank, rank);
    Eigen::MatrixXd rc = Eigen::MatrixXd::Zero(3, rank);
    for (Eigen::Index m = 0; m < markers; ++m) {
      gc.noalias() += seen_gram[m].cwiseProduct(b.row(m).transpose() * b.row(m));
      for (int d = 0; d < 3; ++d) rc.row(d) += b.row(m).cwiseProduct(p.row(3 * m + d));
    }
    const double scale_c = gc.trace() / rank;
    for (int d = 0; d < 3; ++d) {
      c.row(d) = SolveProx(gc, rc.row(d).transpose(), c.row(d).transpose(), scale_c, options_.ridge, 0.0).transpose();
    }
    NormalizeColumns(&b, &a);
    NormalizeColumns(&c, &a);
    // X block: the model fills the missing entries.
    k = KhatriRao(b, c);
    model.noalias() = a * k.transpose();
    ImputeMissing(model.rowwise() + mean, obs, &x);
    if (!x.allFinite() || !a.allFinite()) {
      return Status::Internal(name_ + ": non-finite factors at sweep " + std::to_string(it));
    }
    change = (x - previous).norm() / std::max((x.rowwise() - mean).norm(), 1e-300);
    if (change < options_.tolerance) {
      converged = true;
      break;
    }
  }
  KeepNeverObserved(start, problem.observed, &x);
  const Eigen::MatrixXd residual = (x.rowwise() - mean - model).cwiseProduct(w.observed);
  double objective = 0.5 * residual.squaredNorm();
  if (smooth && frames > 1) {
    objective += 0.5 * options_.smoothness * (a.bottomRows(frames - 1) - a.topRows(frames - 1)).squaredNorm();
  }

  out->completed_mm = std::move(x);
  out->summary.termination = converged ? Termination::kConverged : Termination::kMaxIterations;
  out->summary.iterations = std::min(it, options_.max_iterations);
  out->summary.final_residual = change;
  out->summary.objective = objective;
  out->summary.rank = rank;
  out->summary.notes = "CP rank " + std::to_string(rank) + (smooth ? ", alpha " + std::to_string(options_.smoothness) : "");
  return Status::Ok();
}

namespace {

Result<std::unique_ptr<WindowSolver>> MakeCp(const std::string& name, const SolverParams& params, bool smooth) {
  CpOptions options;
  if (smooth) {
    options.smoothness = 1.0;
    // A smooth_cp sweep solves a block-tridiagonal system over the frames
    // (O(F R^3)); 60 sweeps keep the whole 3990-frame HDM recording near half a
    // minute at the automatic rank (it stops earlier when converged, and
    // says so when not).
    options.max_iterations = 60;
  }
  ParamReader reader(name, params);
  reader.Read("rank", &options.rank);
  reader.Read("max_rank", &options.max_rank);
  reader.Read("energy", &options.energy);
  reader.Read("max_iterations", &options.max_iterations);
  reader.Read("tolerance", &options.tolerance);
  reader.Read("ridge", &options.ridge);
  int seed = static_cast<int>(options.seed);
  reader.Read("seed", &seed);
  options.seed = static_cast<uint64_t>(seed);
  if (smooth) {
    reader.Read("alpha", &options.smoothness);
  }
  if (Status s = reader.Finish(); !s.ok()) return s;
  if (Status s = options.Validate(); !s.ok()) return Status::InvalidArgument(name + s.message().substr(2));
  return std::unique_ptr<WindowSolver>(std::make_unique<CpCompletionSolver>(name, options));
}

}  // namespace

Result<std::unique_ptr<WindowSolver>> MakeCpSolver(const SolverParams& params) { return MakeCp("cp", params, false); }
Result<std::unique_ptr<WindowSolver>> MakeSmoothCpSolver(const SolverParams& params) {
  return MakeCp("smooth_cp", params, true);
}

}  // namespace mend::streaming::solvers
