#include "streaming/solvers/spectral.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>

namespace mend::streaming::solvers {

namespace {

// Eigen-decomposition of a symmetric PSD Gram matrix, reordered descending,
// eigenvalues clamped at 0 and turned into singular values.
void SortedEigen(const Eigen::MatrixXd& gram, Eigen::VectorXd* s, Eigen::MatrixXd* vecs) {
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);
  const Eigen::Index k = gram.rows();
  s->resize(k);
  vecs->resize(k, k);
  for (Eigen::Index i = 0; i < k; ++i) {
    const Eigen::Index j = k - 1 - i;  // ascending -> descending
    (*s)(i) = std::sqrt(std::max(eig.eigenvalues()(j), 0.0));
    vecs->col(i) = eig.eigenvectors().col(j);
  }
}

}  // namespace

ThinSvd GramSvd(const Eigen::MatrixXd& a, bool with_u) {
  ThinSvd out;
  if (a.size() == 0) return out;
  if (a.rows() >= a.cols()) {
    Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(a.cols(), a.cols());
    gram.selfadjointView<Eigen::Lower>().rankUpdate(a.transpose());
    gram.triangularView<Eigen::Upper>() = gram.transpose();
    SortedEigen(gram, &out.singular_values, &out.v);
    if (with_u) {
      out.u = a * out.v;
      const double floor = 1e-12 * out.singular_values(0);
      for (Eigen::Index i = 0; i < out.u.cols(); ++i) {
        const double s = out.singular_values(i);
        if (s > floor && s > 0) out.u.col(i) /= s; else out.u.col(i).setZero();
      }
    }
  } else {
    Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(a.rows(), a.rows());
    gram.selfadjointView<Eigen::Lower>().rankUpdate(a);
    gram.triangularView<Eigen::Upper>() = gram.transpose();
    Eigen::MatrixXd u;
    SortedEigen(gram, &out.singular_values, &u);
    out.v = a.transpose() * u;
    const double floor = out.singular_values.size() ? 1e-12 * out.singular_values(0) : 0.0;
    for (Eigen::Index i = 0; i < out.v.cols(); ++i) {
      const double s = out.singular_values(i);
      if (s > floor && s > 0) out.v.col(i) /= s; else out.v.col(i).setZero();
    }
    if (with_u) out.u = std::move(u);
  }
  return out;
}

Eigen::MatrixXd ApplySpectralMap(const Eigen::MatrixXd& a, const SpectralMap& phi,
                                 Eigen::VectorXd* singular_values, int* rank) {
  if (a.size() == 0) {
    if (singular_values) singular_values->resize(0);
    if (rank) *rank = 0;
    return a;
  }
  const bool tall = a.rows() >= a.cols();
  const Eigen::Index k = std::min(a.rows(), a.cols());
  Eigen::MatrixXd gram = Eigen::MatrixXd::Zero(tall ? a.cols() : a.rows(), tall ? a.cols() : a.rows());
  if (tall) {
    gram.selfadjointView<Eigen::Lower>().rankUpdate(a.transpose());
  } else {
    gram.selfadjointView<Eigen::Lower>().rankUpdate(a);
  }
  gram.triangularView<Eigen::Upper>() = gram.transpose();
  Eigen::VectorXd s;
  Eigen::MatrixXd vecs;
  SortedEigen(gram, &s, &vecs);
  const double floor = s(0) * 1e-12;
  Eigen::VectorXd factor = Eigen::VectorXd::Zero(k);
  int kept = 0;
  Eigen::Index last = -1;
  for (Eigen::Index i = 0; i < k; ++i) {
    if (s(i) <= floor || s(i) <= 0) break;
    const double shrunk = phi(s(i), static_cast<int>(i));
    if (shrunk > 0) {
      factor(i) = shrunk / s(i);
      ++kept;
      last = i;
    }
  }
  if (singular_values) *singular_values = s;
  if (rank) *rank = kept;
  if (last < 0) return Eigen::MatrixXd::Zero(a.rows(), a.cols());
  // Only the leading columns with a nonzero factor matter.
  const Eigen::Index used = last + 1;
  const Eigen::MatrixXd basis = vecs.leftCols(used);
  const Eigen::MatrixXd weighted = basis * factor.head(used).asDiagonal();
  if (tall) {
    // X = A V diag(f) V^T
    return (a * basis) * weighted.transpose();
  }
  // X = U diag(f) U^T A
  return weighted * (basis.transpose() * a);
}

double GeneralizedSoftThreshold(double s, double lambda, double p, int iterations) {
  if (s <= 0 || lambda <= 0) return std::max(s, 0.0);
  if (p >= 1.0) return std::max(s - lambda, 0.0);
  const double base = 2.0 * lambda * (1.0 - p);
  const double tau = std::pow(base, 1.0 / (2.0 - p)) + lambda * p * std::pow(base, (p - 1.0) / (2.0 - p));
  if (s <= tau) return 0.0;
  double x = s;
  for (int k = 0; k < iterations; ++k) x = s - lambda * p * std::pow(x, p - 1.0);
  return std::max(x, 0.0);
}

double SchattenThresholdConstant(double p) {
  if (p >= 1.0) return 1.0;
  const double base = 2.0 * (1.0 - p);
  return std::pow(base, 1.0 / (2.0 - p)) + p * std::pow(base, (p - 1.0) / (2.0 - p));
}

}  // namespace mend::streaming::solvers
