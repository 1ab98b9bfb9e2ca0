#include "streaming/solvers/cp_completion.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Sparse>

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

// Solves a * gram = rhs for a (gram symmetric positive semidefinite), with a
// tiny ridge so a vanished component cannot make it singular.
Eigen::MatrixXd SolveGram(const Eigen::MatrixXd& gram, const Eigen::MatrixXd& rhs) {
  const Eigen::Index r = gram.rows();
  const double ridge = 1e-12 * std::max(gram.trace() / static_cast<double>(r), 1e-300);
  Eigen::MatrixXd g = gram;
  g.diagonal().array() += ridge;
  return g.ldlt().solve(rhs.transpose()).transpose();
}

// D^T D for the difference operator of the given order on n samples.
Eigen::SparseMatrix<double> DifferenceGram(Eigen::Index n, int order) {
  std::vector<Eigen::Triplet<double>> t;
  const std::vector<double> stencil = order == 1 ? std::vector<double>{-1, 1} : std::vector<double>{1, -2, 1};
  const Eigen::Index width = static_cast<Eigen::Index>(stencil.size());
  Eigen::SparseMatrix<double> d(std::max<Eigen::Index>(n - width + 1, 0), n);
  for (Eigen::Index i = 0; i + width <= n; ++i) {
    for (Eigen::Index j = 0; j < width; ++j) t.emplace_back(i, i + j, stencil[j]);
  }
  d.setFromTriplets(t.begin(), t.end());
  return Eigen::SparseMatrix<double>(d.transpose() * d);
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
  if (difference_order != 1 && difference_order != 2) return Status::InvalidArgument("cp: order must be 1 or 2");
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
  int rank = options_.rank;
  if (rank == 0) {
    const Eigen::MatrixXd centred = x.rowwise() - mean;
    Eigen::VectorXd ev;
    LeadingEigenvectors(centred.transpose() * centred, 0, &ev);
    const int r1 = RankForEnergy(ev, options_.energy, static_cast<int>(ev.size()));
    rank = std::clamp(3 * r1, 3, options_.max_rank);
  }

  // Deterministic start: B and C from the leading eigenvectors of the mode-2
  // and mode-3 Gram matrices of the centred start (a truncated HOSVD), seeded
  // uniform columns where those run out; A from the first least-squares update.
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(frames, rank);
  Eigen::MatrixXd b = SeededUniform(markers, rank, options_.seed);
  Eigen::MatrixXd c = SeededUniform(3, rank, options_.seed + 1);
  {
    const Eigen::MatrixXd centred = x.rowwise() - mean;
    const Eigen::MatrixXd gram = centred.transpose() * centred;
    const Eigen::MatrixXd lb = LeadingEigenvectors(MarkerGram(gram), std::min<Eigen::Index>(rank, markers));
    const Eigen::MatrixXd lc = LeadingEigenvectors(CoordinateGram(gram), std::min(rank, 3));
    b.leftCols(lb.cols()) = lb;
    c.leftCols(lc.cols()) = lc;
    Eigen::MatrixXd ones = Eigen::MatrixXd::Ones(1, rank);
    NormalizeColumns(&b, &ones);
    NormalizeColumns(&c, &ones);
  }

  const bool smooth = options_.smoothness > 0;
  Eigen::SparseMatrix<double> diff_gram;
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> banded;
  Eigen::SparseMatrix<double> identity(frames, frames);
  if (smooth) {
    diff_gram = DifferenceGram(frames, options_.difference_order) * options_.smoothness;
    identity.setIdentity();
    banded.analyzePattern(diff_gram + identity);
  }

  Eigen::MatrixXd model = Eigen::MatrixXd::Zero(frames, 3 * markers);
  Eigen::MatrixXd previous;
  double change = 0;
  int it = 0;
  bool converged = false;
  for (it = 1; it <= options_.max_iterations; ++it) {
    // Offset block: the column mean of what the CP part does not explain.
    mean = (x - model).colwise().mean();
    const Eigen::MatrixXd y = x.rowwise() - mean;
    // A block.
    Eigen::MatrixXd k = KhatriRao(b, c);
    const Eigen::MatrixXd yk = y * k;
    const Eigen::MatrixXd gram_a = (b.transpose() * b).cwiseProduct(c.transpose() * c);
    if (!smooth) {
      a = SolveGram(gram_a, yk);
    } else {
      // A G + D^T D A alpha = Y K: in the eigenbasis of G, one banded solve per
      // component.
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram_a);
      const Eigen::MatrixXd rhs = yk * eig.eigenvectors();
      Eigen::MatrixXd at(frames, rank);
      for (int r = 0; r < rank; ++r) {
        const double lambda = std::max(eig.eigenvalues()(r), 0.0) + 1e-12;
        banded.factorize(diff_gram + lambda * identity);
        if (banded.info() != Eigen::Success) return Status::Internal("smooth_cp: banded factorisation failed");
        at.col(r) = banded.solve(rhs.col(r));
      }
      a = at * eig.eigenvectors().transpose();
    }
    // B and C blocks from P = Y^T A.
    const Eigen::MatrixXd p = y.transpose() * a;
    const Eigen::MatrixXd ata = a.transpose() * a;
    Eigen::MatrixXd mb(markers, rank);
    for (Eigen::Index m = 0; m < markers; ++m) {
      mb.row(m) = c.row(0).cwiseProduct(p.row(3 * m)) + c.row(1).cwiseProduct(p.row(3 * m + 1)) +
                  c.row(2).cwiseProduct(p.row(3 * m + 2));
    }
    b = SolveGram(ata.cwiseProduct(c.transpose() * c), mb);
    Eigen::MatrixXd mc = Eigen::MatrixXd::Zero(3, rank);
    for (Eigen::Index m = 0; m < markers; ++m) {
      for (int d = 0; d < 3; ++d) mc.row(d) += b.row(m).cwiseProduct(p.row(3 * m + d));
    }
    c = SolveGram(ata.cwiseProduct(b.transpose() * b), mc);
    NormalizeColumns(&b, &a);
    NormalizeColumns(&c, &a);
    // X block: the model fills the missing entries.
    k = KhatriRao(b, c);
    model.noalias() = a * k.transpose();
    previous = x;
    ImputeMissing(model.rowwise() + mean, w.observed, &x);
    if (!x.allFinite() || !a.allFinite()) {
      return Status::Internal(name_ + ": non-finite factors at sweep " + std::to_string(it));
    }
    const Eigen::MatrixXd centred = x.rowwise() - mean;
    change = (x - previous).norm() / std::max(centred.norm(), 1e-300);
    if (change < options_.tolerance) {
      converged = true;
      break;
    }
  }
  const Eigen::MatrixXd residual = (x.rowwise() - mean - model).cwiseProduct(w.observed);
  double objective = 0.5 * residual.squaredNorm();
  if (smooth) objective += 0.5 * (a.transpose() * diff_gram * a).trace();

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
  if (smooth) options.smoothness = 1.0;
  ParamReader reader(name, params);
  reader.Read("rank", &options.rank);
  reader.Read("max_rank", &options.max_rank);
  reader.Read("energy", &options.energy);
  reader.Read("max_iterations", &options.max_iterations);
  reader.Read("tolerance", &options.tolerance);
  int seed = static_cast<int>(options.seed);
  reader.Read("seed", &seed);
  options.seed = static_cast<uint64_t>(seed);
  if (smooth) {
    reader.Read("alpha", &options.smoothness);
    reader.Read("order", &options.difference_order);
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
