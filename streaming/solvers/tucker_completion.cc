#include "streaming/solvers/tucker_completion.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

#include "streaming/solvers/marker_tensor.h"

namespace mend::streaming::solvers {

namespace {

// Left singular vectors of w (rows x cols) for its `rank` largest singular
// values, via the small Gram w^T w; completed to an orthonormal set by the
// polar factor (which also fixes vanishing singular values).
Eigen::MatrixXd LeftSingularVectors(const Eigen::MatrixXd& w, Eigen::Index rank) {
  const Eigen::MatrixXd v = LeadingEigenvectors(w.transpose() * w, rank);
  Eigen::MatrixXd u = w * v;
  // Directions with no energy get a deterministic filler before the polar step.
  for (Eigen::Index j = 0; j < u.cols(); ++j) {
    if (u.col(j).norm() < 1e-12 * std::max(w.norm(), 1e-300)) u(j % u.rows(), j) += 1.0;
  }
  return PolarFactor(u);
}

// The Procrustes block update polar(target + rho s A), s = ||target|| / sqrt(R).
Eigen::MatrixXd ProxPolar(const Eigen::MatrixXd& target, const Eigen::MatrixXd& current, double rho) {
  if (rho <= 0) return PolarFactor(target);
  const double s = target.norm() / std::sqrt(static_cast<double>(std::max<Eigen::Index>(target.cols(), 1)));
  return PolarFactor(target + rho * s * current);
}

// Singular value thresholding of y (rows >> cols) through its column Gram.
Eigen::MatrixXd Svt(const Eigen::MatrixXd& y, double tau, double* nuclear) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(y.transpose() * y);
  const Eigen::VectorXd s = eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  Eigen::VectorXd shrink(s.size());
  double sum = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    shrink(i) = s(i) > tau ? 1.0 - tau / s(i) : 0.0;
    sum += std::max(s(i) - tau, 0.0);
  }
  *nuclear = sum;
  const Eigen::MatrixXd& v = eig.eigenvectors();
  return (y * v) * shrink.asDiagonal() * v.transpose();
}

}  // namespace

Status TuckerOptions::Validate() const {
  if (time_rank < 0) return Status::InvalidArgument("tucker: r1 (time_rank) must be >= 0 (0 = automatic)");
  if (marker_rank < 0) return Status::InvalidArgument("tucker: r2 (marker_rank) must be >= 0 (0 = automatic)");
  if (coordinate_rank < 1 || coordinate_rank > 3) return Status::InvalidArgument("tucker: r3 (coordinate_rank) must be 1, 2 or 3");
  if (!(energy > 0 && energy <= 1)) return Status::InvalidArgument("tucker: energy must be in (0, 1]");
  if (max_time_rank < 1) return Status::InvalidArgument("tucker: max_time_rank must be >= 1");
  if (!(proximal >= 0) || !std::isfinite(proximal)) return Status::InvalidArgument("tucker: rho (proximal) must be >= 0");
  if (!(nuclear_weight >= 0 && nuclear_weight < 1)) return Status::InvalidArgument("tucker: lambda (nuclear_weight) must be in [0, 1)");
  if (max_iterations < 1) return Status::InvalidArgument("tucker: max_iterations must be >= 1");
  if (!(tolerance > 0) || !std::isfinite(tolerance)) return Status::InvalidArgument("tucker: tolerance must be > 0");
  return Status::Ok();
}

Status TuckerCompletionSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  using Strided = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
  const Eigen::Index frames = problem.frame_count();
  const Eigen::Index markers = problem.marker_count();
  FilledWindow w = FillForStart(problem);
  Eigen::MatrixXd& x = w.x_mm;
  const double rho = options_.proximal;

  // Ranks and HOSVD start from the centred start.
  Eigen::RowVectorXd mean = x.colwise().mean();
  Eigen::MatrixXd y = x.rowwise() - mean;
  const Eigen::MatrixXd gram = y.transpose() * y;
  Eigen::VectorXd ev1, ev2;
  LeadingEigenvectors(gram, 0, &ev1);
  const Eigen::MatrixXd marker_gram = MarkerGram(gram);
  LeadingEigenvectors(marker_gram, 0, &ev2);
  Eigen::Index r3 = options_.coordinate_rank;
  Eigen::Index r2 = options_.marker_rank > 0 ? options_.marker_rank
                                             : RankForEnergy(ev2, options_.energy, static_cast<int>(markers));
  Eigen::Index r1 = options_.time_rank > 0 ? options_.time_rank
                                           : RankForEnergy(ev1, options_.energy, options_.max_time_rank);
  r2 = std::clamp<Eigen::Index>(r2, 1, markers);
  r1 = std::clamp<Eigen::Index>(r1, 1, std::min(frames, r2 * r3));
  r2 = std::min(r2, r1 * r3);
  r3 = std::min(r3, r1 * r2);

  Eigen::MatrixXd a2 = LeadingEigenvectors(marker_gram, r2);
  Eigen::MatrixXd a3 = LeadingEigenvectors(CoordinateGram(gram), r3);
  Eigen::MatrixXd wide = ModeProduct2(ModeProduct3(y, markers, a3.transpose()), r3, a2.transpose());  // F x R2R3
  Eigen::MatrixXd a1 = LeftSingularVectors(wide, r1);
  Eigen::MatrixXd core = a1.transpose() * wide;  // R1 x R2R3

  const bool tnn = options_.nuclear_weight > 0;
  double tau = 0;
  if (tnn) {
    Eigen::VectorXd top = ev1.head(1).cwiseSqrt();
    tau = options_.nuclear_weight * (ev1.size() ? top(0) : 0.0) / (1.0 + rho);
  }

  Eigen::MatrixXd model = Eigen::MatrixXd::Zero(frames, 3 * markers);
  Eigen::MatrixXd previous;
  double change = 0, nuclear = 0;
  int it = 0;
  bool converged = false;
  for (it = 1; it <= options_.max_iterations; ++it) {
    mean = (x - model).colwise().mean();
    y = x.rowwise() - mean;
    // A1 block.
    wide = ModeProduct2(ModeProduct3(y, markers, a3.transpose()), r3, a2.transpose());
    a1 = ProxPolar(wide * core.transpose(), a1, rho);
    // A2 block: sum over k of V_k^T G_k with V = (A1^T Y) x_3 A3^T.
    const Eigen::MatrixXd u = a1.transpose() * y;                         // R1 x 3M
    const Eigen::MatrixXd v = ModeProduct3(u, markers, a3.transpose());   // R1 x M R3
    Eigen::MatrixXd t2 = Eigen::MatrixXd::Zero(markers, r2);
    for (Eigen::Index k = 0; k < r3; ++k) {
      Strided vk(v.data() + k * r1, r1, markers, Eigen::OuterStride<>(r1 * r3));
      Strided gk(core.data() + k * r1, r1, r2, Eigen::OuterStride<>(r1 * r3));
      t2.noalias() += vk.transpose() * gk;
    }
    a2 = ProxPolar(t2, a2, rho);
    // A3 block: sum over j of V'_j^T G_j with V' = (A1^T Y) x_2 A2^T.
    const Eigen::MatrixXd vp = ModeProduct2(u, 3, a2.transpose());        // R1 x R2 3
    Eigen::MatrixXd t3 = Eigen::MatrixXd::Zero(3, r3);
    for (Eigen::Index j = 0; j < r2; ++j) {
      t3.noalias() += vp.middleCols(3 * j, 3).transpose() * core.middleCols(j * r3, r3);
    }
    a3 = ProxPolar(t3, a3, rho);
    // G block.
    const Eigen::MatrixXd fresh = ModeProduct3(vp, r2, a3.transpose());   // R1 x R2R3
    core = rho > 0 ? Eigen::MatrixXd((fresh + rho * core) / (1.0 + rho)) : fresh;
    // X block.
    model = ModeProduct3(ModeProduct2(a1 * core, r3, a2), markers, a3);
    previous = x;
    Eigen::MatrixXd target = model.rowwise() + mean;
    if (rho > 0) target = (target + rho * x) / (1.0 + rho);
    ImputeMissing(target, w.observed, &x);
    if (tnn) {
      Eigen::MatrixXd shrunk = Svt(x.rowwise() - mean, tau, &nuclear);
      ImputeMissing(shrunk.rowwise() + mean, w.observed, &x);
    }
    if (!x.allFinite() || !core.allFinite()) {
      return Status::Internal(name_ + ": non-finite iterate at sweep " + std::to_string(it));
    }
    change = (x - previous).norm() / std::max((x.rowwise() - mean).norm(), 1e-300);
    if (change < options_.tolerance) {
      converged = true;
      break;
    }
  }
  const Eigen::MatrixXd residual = (x.rowwise() - mean - model).cwiseProduct(w.observed);
  out->completed_mm = std::move(x);
  out->summary.termination = converged ? Termination::kConverged : Termination::kMaxIterations;
  out->summary.iterations = std::min(it, options_.max_iterations);
  out->summary.final_residual = change;
  out->summary.objective = 0.5 * residual.squaredNorm() + tau * (1.0 + rho) * nuclear;
  out->summary.rank = static_cast<int>(r1);
  out->summary.notes = "Tucker ranks (" + std::to_string(r1) + ", " + std::to_string(r2) + ", " + std::to_string(r3) + ")";
  return Status::Ok();
}

namespace {

Result<std::unique_ptr<WindowSolver>> MakeTucker(const std::string& name, const SolverParams& params, bool tnn) {
  TuckerOptions options;
  if (tnn) options.nuclear_weight = 0.01;
  ParamReader reader(name, params);
  reader.Read("r1", &options.time_rank);
  reader.Read("r2", &options.marker_rank);
  reader.Read("r3", &options.coordinate_rank);
  reader.Read("energy", &options.energy);
  reader.Read("max_time_rank", &options.max_time_rank);
  reader.Read("rho", &options.proximal);
  reader.Read("max_iterations", &options.max_iterations);
  reader.Read("tolerance", &options.tolerance);
  if (tnn) reader.Read("lambda", &options.nuclear_weight);
  if (Status s = reader.Finish(); !s.ok()) return s;
  if (Status s = options.Validate(); !s.ok()) return Status::InvalidArgument(name + s.message().substr(6));
  return std::unique_ptr<WindowSolver>(std::make_unique<TuckerCompletionSolver>(name, options));
}

}  // namespace

Result<std::unique_ptr<WindowSolver>> MakeTuckerSolver(const SolverParams& params) {
  return MakeTucker("tucker", params, false);
}
Result<std::unique_ptr<WindowSolver>> MakeTuckerTnnSolver(const SolverParams& params) {
  return MakeTucker("tucker_tnn", params, true);
}

}  // namespace mend::streaming::solvers
