#include "streaming/solvers/tucker_completion.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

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

// Re-orthonormalises factor n (A = Q R, thin) and moves R into the core
// (R1 x R2R3, column j R3 + k): the model G x_n A is unchanged.
void GaugeToCore(Eigen::MatrixXd* factor, int mode, Eigen::Index r2, Eigen::Index r3, Eigen::MatrixXd* core) {
  const Eigen::Index rows = factor->rows(), cols = factor->cols();
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(*factor);
  const Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(rows, cols);
  const Eigen::MatrixXd r = q.transpose() * *factor;  // cols x cols
  *factor = q;
  if (mode == 1) {
    *core = r * *core;
  } else if (mode == 2) {
    *core = ModeProduct2(*core, r3, r);
  } else {
    *core = ModeProduct3(*core, r2, r);
  }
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
  if (!(ridge >= 0) || !std::isfinite(ridge)) return Status::InvalidArgument("tucker: ridge must be >= 0");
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

  // Ranks and HOSVD start from the centred start, its spatial part from the
  // complete frames when there are enough of them (interpolated gaps would
  // otherwise seed the factors with straight-line artefacts).
  Eigen::RowVectorXd mean = x.colwise().mean();
  Eigen::MatrixXd y = x.rowwise() - mean;
  const Eigen::MatrixXd gram = SpatialGram(x, problem.observed);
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
    tau = options_.nuclear_weight * (ev1.size() ? top(0) : 0.0);
  }

  const std::vector<MissingPattern> patterns = GroupFramesByMissing(problem.observed);
  const std::vector<std::vector<int>> missing = MissingFramesPerMarker(problem.observed);
  const Eigen::MatrixXd& obs = w.observed;
  const Eigen::MatrixXd start = x;
  Eigen::MatrixXd model = Eigen::MatrixXd::Zero(frames, 3 * markers);
  Eigen::MatrixXd previous;
  double change = 0, nuclear = 0;
  int it = 0;
  bool converged = false;
  for (it = 1; it <= options_.max_iterations; ++it) {
    previous = x;
    mean = MaskedColumnMean(x - model, obs);
    y = x.rowwise() - mean;
    const Eigen::MatrixXd ym = y.cwiseProduct(obs);  // observed entries only
    // A1 block (with the missing entries): each frame's temporal row by least
    // squares on its observed entries, basis H = G x_2 A2 x_3 A3 (R1 x 3M).
    {
      const Eigen::MatrixXd basis = ModeProduct3(ModeProduct2(core, r3, a2), markers, a3);
      const Eigen::MatrixXd coeff = MaskedRowLeastSquares(y, problem.observed, patterns, basis, options_.ridge, &a1, rho);
      a1 = coeff;
      GaugeToCore(&a1, 1, r2, r3, &core);
    }
    // A2 block: row m by least squares on marker m's observed frames, with
    // Z = G x_1 A1 x_3 A3 (F x R2 x 3, column 3j + c).
    {
      const Eigen::MatrixXd z = ModeProduct3(a1 * core, r2, a3);
      Eigen::MatrixXd full = Eigen::MatrixXd::Zero(r2, r2);
      for (int c = 0; c < 3; ++c) {
        Strided zc(z.data() + c * frames, frames, r2, Eigen::OuterStride<>(frames * 3));
        full.noalias() += zc.transpose() * zc;
      }
      const double scale = full.trace() / static_cast<double>(r2);
      Eigen::MatrixXd next(markers, r2);
      for (Eigen::Index m = 0; m < markers; ++m) {
        Eigen::MatrixXd g = full;
        Eigen::VectorXd rhs = Eigen::VectorXd::Zero(r2);
        for (int c = 0; c < 3; ++c) {
          Strided zc(z.data() + c * frames, frames, r2, Eigen::OuterStride<>(frames * 3));
          for (int f : missing[m]) g.noalias() -= zc.row(f).transpose() * zc.row(f);
          rhs.noalias() += zc.transpose() * ym.col(3 * m + c);
        }
        next.row(m) = SolveProx(g, rhs, a2.row(m).transpose(), scale, options_.ridge, rho).transpose();
      }
      a2 = next;
      GaugeToCore(&a2, 2, r2, r3, &core);
    }
    // A3 block: the coordinate factor by least squares on all observed
    // entries, with W = G x_1 A1 x_2 A2 (F x M x R3, column m R3 + k).
    {
      const Eigen::MatrixXd wm = ModeProduct2(a1 * core, r3, a2);
      Eigen::MatrixXd g = Eigen::MatrixXd::Zero(r3, r3);
      Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(3, r3);
      for (Eigen::Index m = 0; m < markers; ++m) {
        const auto block = wm.middleCols(m * r3, r3);
        g.noalias() += block.transpose() * block;
        for (int f : missing[m]) g.noalias() -= block.row(f).transpose() * block.row(f);
        rhs.noalias() += ym.middleCols(3 * m, 3).transpose() * block;
      }
      Eigen::MatrixXd next(3, r3);
      const double scale = g.trace() / static_cast<double>(r3);
      for (int c = 0; c < 3; ++c) {
        next.row(c) = SolveProx(g, rhs.row(c).transpose(), a3.row(c).transpose(), scale, options_.ridge, rho).transpose();
      }
      a3 = next;
      GaugeToCore(&a3, 3, r2, r3, &core);
    }
    // G block on the completed X (missing entries at the model's values: the
    // majorisation step of the masked fit), then the X block.
    model = ModeProduct3(ModeProduct2(a1 * core, r3, a2), markers, a3);
    ImputeMissing(model.rowwise() + mean, obs, &x);
    y = x.rowwise() - mean;
    {
      const Eigen::MatrixXd fresh =
          ModeProduct3(ModeProduct2(a1.transpose() * y, 3, a2.transpose()), r2, a3.transpose());  // R1 x R2R3
      core = rho > 0 ? Eigen::MatrixXd((fresh + rho * core) / (1.0 + rho)) : fresh;
    }
    model = ModeProduct3(ModeProduct2(a1 * core, r3, a2), markers, a3);
    ImputeMissing(model.rowwise() + mean, obs, &x);
    if (tnn) {
      // Eq. 37: one singular value thresholding of the centred mode-1
      // unfolding, observed entries restored.
      Eigen::MatrixXd shrunk = Svt(x.rowwise() - mean, tau, &nuclear);
      ImputeMissing(shrunk.rowwise() + mean, obs, &x);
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
  KeepNeverObserved(start, problem.observed, &x);
  const Eigen::MatrixXd residual = (x.rowwise() - mean - model).cwiseProduct(w.observed);
  out->completed_mm = std::move(x);
  out->summary.termination = converged ? Termination::kConverged : Termination::kMaxIterations;
  out->summary.iterations = std::min(it, options_.max_iterations);
  out->summary.final_residual = change;
  out->summary.objective = 0.5 * residual.squaredNorm() + tau * nuclear;
  out->summary.rank = static_cast<int>(r1);
  out->summary.notes = "Tucker ranks (" + std::to_string(r1) + ", " + std::to_string(r2) + ", " + std::to_string(r3) + ")";
  return Status::Ok();
}

namespace {

Result<std::unique_ptr<WindowSolver>> MakeTucker(const std::string& name, const SolverParams& params, bool tnn) {
  TuckerOptions options;
  if (tnn) options.nuclear_weight = 0.002;
  ParamReader reader(name, params);
  reader.Read("r1", &options.time_rank);
  reader.Read("r2", &options.marker_rank);
  reader.Read("r3", &options.coordinate_rank);
  reader.Read("energy", &options.energy);
  reader.Read("max_time_rank", &options.max_time_rank);
  reader.Read("rho", &options.proximal);
  reader.Read("ridge", &options.ridge);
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
