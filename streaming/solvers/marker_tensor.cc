#include "streaming/solvers/marker_tensor.h"

#include <algorithm>
#include <map>
#include <random>

#include <Eigen/Cholesky>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

namespace mend::streaming::solvers {

FilledWindow FillForStart(const WindowProblem& problem) {
  FilledWindow w;
  if (problem.warm_start != nullptr && problem.warm_start->completed_mm.size() != 0) {
    w.x_mm = problem.warm_start->completed_mm;
    RestoreObserved(problem.positions_mm, problem.observed, &w.x_mm);
  } else {
    w.x_mm = InterpolateGaps(problem.positions_mm, problem.observed);
  }
  w.observed = CoordinateWeights(problem.observed);
  return w;
}

void ImputeMissing(const Eigen::MatrixXd& model, const Eigen::MatrixXd& observed, Eigen::MatrixXd* x) {
  *x = (observed.array() > 0.5).select(*x, model);
}

std::vector<MissingPattern> GroupFramesByMissing(const Mask& observed) {
  std::map<std::vector<int>, std::vector<int>> groups;
  std::vector<int> missing;
  for (Eigen::Index f = 0; f < observed.rows(); ++f) {
    missing.clear();
    for (Eigen::Index m = 0; m < observed.cols(); ++m) {
      if (!observed(f, m)) missing.push_back(static_cast<int>(m));
    }
    if (!missing.empty()) groups[missing].push_back(static_cast<int>(f));
  }
  std::vector<MissingPattern> out;
  out.reserve(groups.size());
  for (auto& [key, frames] : groups) out.push_back({key, std::move(frames)});
  return out;
}

Eigen::MatrixXd PatternGram(const Eigen::MatrixXd& full_gram, const Eigen::MatrixXd& basis,
                            const std::vector<int>& missing_markers) {
  Eigen::MatrixXd g = full_gram;
  for (int m : missing_markers) {
    const auto cols = basis.middleCols(3 * m, 3);
    g.noalias() -= cols * cols.transpose();
  }
  return g;
}

std::vector<std::vector<int>> MissingFramesPerMarker(const Mask& observed) {
  std::vector<std::vector<int>> out(observed.cols());
  for (Eigen::Index m = 0; m < observed.cols(); ++m) {
    for (Eigen::Index f = 0; f < observed.rows(); ++f) {
      if (!observed(f, m)) out[m].push_back(static_cast<int>(f));
    }
  }
  return out;
}

Eigen::MatrixXd MaskedRowLeastSquares(const Eigen::MatrixXd& y, const Mask& observed,
                                      const std::vector<MissingPattern>& patterns,
                                      const Eigen::MatrixXd& basis, double ridge_relative,
                                      const Eigen::MatrixXd* prior, double rho) {
  const Eigen::Index r = basis.rows();
  const Eigen::MatrixXd weights = CoordinateWeights(observed);
  const Eigen::MatrixXd full = basis * basis.transpose();
  const double s = std::max(full.trace() / static_cast<double>(std::max<Eigen::Index>(r, 1)), 1e-300);
  const bool prox = rho > 0 && prior != nullptr;
  Eigen::MatrixXd rhs = y.cwiseProduct(weights) * basis.transpose();  // F x R
  if (prox) rhs += (rho * s) * *prior;
  const double diag = (ridge_relative + (prox ? rho : 0.0)) * s;
  Eigen::MatrixXd g = full;
  g.diagonal().array() += diag;
  // Complete frames: one factorisation for all of them.
  Eigen::MatrixXd out = g.ldlt().solve(rhs.transpose()).transpose();
  for (const MissingPattern& p : patterns) {
    Eigen::MatrixXd gp = PatternGram(full, basis, p.missing_markers);
    gp.diagonal().array() += diag;
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(gp);
    Eigen::MatrixXd b(r, p.frames.size());
    for (size_t i = 0; i < p.frames.size(); ++i) b.col(i) = rhs.row(p.frames[i]).transpose();
    const Eigen::MatrixXd sol = ldlt.solve(b);
    for (size_t i = 0; i < p.frames.size(); ++i) out.row(p.frames[i]) = sol.col(i).transpose();
  }
  return out;
}

void KeepNeverObserved(const Eigen::MatrixXd& start, const Mask& observed, Eigen::MatrixXd* x) {
  for (Eigen::Index m = 0; m < observed.cols(); ++m) {
    if (!observed.col(m).any()) x->middleCols(3 * m, 3) = start.middleCols(3 * m, 3);
  }
}

Eigen::RowVectorXd MaskedColumnMean(const Eigen::MatrixXd& d, const Eigen::MatrixXd& observed) {
  const Eigen::RowVectorXd count = observed.colwise().sum();
  const Eigen::RowVectorXd sum = d.cwiseProduct(observed).colwise().sum();
  return (count.array() > 0).select(sum.array() / count.array().max(1.0), 0.0);
}

Eigen::VectorXd SolveProx(const Eigen::MatrixXd& g, const Eigen::VectorXd& rhs, const Eigen::VectorXd& prior,
                          double s, double ridge, double rho) {
  s = std::max(s, 1e-300);
  Eigen::MatrixXd a = g;
  a.diagonal().array() += (ridge + rho) * s;
  Eigen::VectorXd b = rhs;
  if (rho > 0) b += rho * s * prior;
  return a.ldlt().solve(b);
}

Eigen::MatrixXd SpatialGram(const Eigen::MatrixXd& x, const Mask& observed) {
  std::vector<int> complete;
  for (Eigen::Index f = 0; f < observed.rows(); ++f) {
    if (observed.row(f).all()) complete.push_back(static_cast<int>(f));
  }
  const Eigen::Index frames = x.rows();
  if (static_cast<Eigen::Index>(complete.size()) >= std::max<Eigen::Index>(30, frames / 10)) {
    Eigen::MatrixXd c(complete.size(), x.cols());
    for (size_t i = 0; i < complete.size(); ++i) c.row(i) = x.row(complete[i]);
    c.rowwise() -= c.colwise().mean();
    return (c.transpose() * c) * (static_cast<double>(frames) / static_cast<double>(complete.size()));
  }
  const Eigen::MatrixXd y = x.rowwise() - x.colwise().mean();
  return y.transpose() * y;
}

Eigen::MatrixXd SeededUniform(Eigen::Index rows, Eigen::Index cols, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Eigen::MatrixXd out(rows, cols);
  for (Eigen::Index j = 0; j < cols; ++j) {
    for (Eigen::Index i = 0; i < rows; ++i) {
      out(i, j) = 2.0 * static_cast<double>(rng() >> 11) * 0x1.0p-53 - 1.0;
    }
  }
  return out;
}

Eigen::MatrixXd ModeProduct3(const Eigen::MatrixXd& x, Eigen::Index i2, const Eigen::MatrixXd& u3) {
  const Eigen::Index i3 = u3.cols();
  const Eigen::Index j3 = u3.rows();
  Eigen::MatrixXd out(x.rows(), i2 * j3);
  for (Eigen::Index a = 0; a < i2; ++a) {
    out.middleCols(a * j3, j3).noalias() = x.middleCols(a * i3, i3) * u3.transpose();
  }
  return out;
}

Eigen::MatrixXd ModeProduct2(const Eigen::MatrixXd& x, Eigen::Index i3, const Eigen::MatrixXd& u2) {
  using Strided = Eigen::Map<const Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
  using StridedOut = Eigen::Map<Eigen::MatrixXd, 0, Eigen::OuterStride<>>;
  const Eigen::Index rows = x.rows();
  const Eigen::Index i2 = u2.cols();
  const Eigen::Index j2 = u2.rows();
  Eigen::MatrixXd out(rows, j2 * i3);
  for (Eigen::Index c = 0; c < i3; ++c) {
    Strided in(x.data() + c * rows, rows, i2, Eigen::OuterStride<>(rows * i3));
    StridedOut dst(out.data() + c * rows, rows, j2, Eigen::OuterStride<>(rows * i3));
    dst.noalias() = in * u2.transpose();
  }
  return out;
}

Eigen::MatrixXd LeadingEigenvectors(const Eigen::MatrixXd& gram, Eigen::Index rank, Eigen::VectorXd* eigenvalues) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);
  const Eigen::Index n = gram.rows();
  rank = std::clamp<Eigen::Index>(rank, 0, n);
  if (eigenvalues != nullptr) *eigenvalues = eig.eigenvalues().reverse().cwiseMax(0.0);
  return eig.eigenvectors().rightCols(rank).rowwise().reverse();
}

Eigen::MatrixXd MarkerGram(const Eigen::MatrixXd& g) {
  const Eigen::Index m = g.rows() / 3;
  Eigen::MatrixXd out(m, m);
  for (Eigen::Index a = 0; a < m; ++a) {
    for (Eigen::Index b = 0; b < m; ++b) {
      out(a, b) = g(3 * a, 3 * b) + g(3 * a + 1, 3 * b + 1) + g(3 * a + 2, 3 * b + 2);
    }
  }
  return out;
}

Eigen::MatrixXd CoordinateGram(const Eigen::MatrixXd& g) {
  const Eigen::Index m = g.rows() / 3;
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(3, 3);
  for (Eigen::Index a = 0; a < m; ++a) out += g.block(3 * a, 3 * a, 3, 3);
  return out;
}

int RankForEnergy(const Eigen::VectorXd& ev, double energy, int cap) {
  const int n = static_cast<int>(ev.size());
  cap = std::clamp(cap, 1, std::max(n, 1));
  const double total = ev.sum();
  if (!(total > 0)) return 1;
  double run = 0;
  for (int k = 0; k < n; ++k) {
    run += ev(k);
    if (run >= energy * total) return std::min(k + 1, cap);
  }
  return std::min(n, cap);
}

Eigen::MatrixXd PolarFactor(const Eigen::MatrixXd& a) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
  return svd.matrixU() * svd.matrixV().transpose();
}

}  // namespace mend::streaming::solvers
