#include "streaming/solvers/spectral.h"

#include <cmath>

#include <Eigen/SVD>
#include <gtest/gtest.h>

namespace mend::streaming::solvers {
namespace {

Eigen::MatrixXd Reference(const Eigen::MatrixXd& a, double tau) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd s = (svd.singularValues().array() - tau).max(0.0);
  return svd.matrixU() * s.asDiagonal() * svd.matrixV().transpose();
}

TEST(GramSvd, MatchesJacobiOnTallAndWide) {
  std::srand(3);
  for (const auto& [rows, cols] : {std::pair{200, 30}, std::pair{20, 45}}) {
    const Eigen::MatrixXd a = Eigen::MatrixXd::Random(rows, cols) * 100.0;
    const ThinSvd s = GramSvd(a, true);
    Eigen::JacobiSVD<Eigen::MatrixXd> ref(a);
    const Eigen::Index k = std::min(rows, cols);
    ASSERT_EQ(s.singular_values.size(), k);
    EXPECT_LT((s.singular_values - ref.singularValues()).norm(), 1e-9 * ref.singularValues()(0));
    EXPECT_LT((s.u * s.singular_values.asDiagonal() * s.v.transpose() - a).norm(), 1e-9 * a.norm());
  }
}

TEST(ApplySpectralMap, SoftThresholdMatchesFullSvd) {
  std::srand(5);
  for (const auto& [rows, cols] : {std::pair{300, 24}, std::pair{18, 40}}) {
    const Eigen::MatrixXd a = Eigen::MatrixXd::Random(rows, cols);
    const double tau = 2.0;
    int rank = 0;
    Eigen::VectorXd s;
    const Eigen::MatrixXd x =
        ApplySpectralMap(a, [tau](double v, int) { return std::max(v - tau, 0.0); }, &s, &rank);
    const Eigen::MatrixXd ref = Reference(a, tau);
    EXPECT_LT((x - ref).norm(), 1e-9 * ref.norm());
    EXPECT_EQ(rank, (s.array() > tau).count());
  }
}

TEST(ApplySpectralMap, RecoversExactLowRank) {
  std::srand(7);
  const Eigen::MatrixXd a = Eigen::MatrixXd::Random(500, 3) * Eigen::MatrixXd::Random(3, 60);
  int rank = 0;
  const Eigen::MatrixXd x = ApplySpectralMap(a, [](double v, int i) { return i < 3 ? v : 0.0; }, nullptr, &rank);
  EXPECT_EQ(rank, 3);
  EXPECT_LT((x - a).norm(), 1e-10 * a.norm());
}

TEST(GeneralizedSoftThreshold, MinimizesTheScalarProblem) {
  for (double p : {0.3, 0.5, 0.8, 1.0}) {
    for (double s : {0.1, 0.8, 1.5, 3.0, 10.0}) {
      const double lambda = 0.7;
      const double x = GeneralizedSoftThreshold(s, lambda, p, 30);
      auto f = [&](double v) { return 0.5 * (v - s) * (v - s) + lambda * std::pow(v, p); };
      double best = f(0.0), best_v = 0.0;
      for (int i = 1; i <= 200000; ++i) {
        const double v = s * i / 200000.0;
        if (f(v) < best) { best = f(v); best_v = v; }
      }
      EXPECT_NEAR(f(x), best, 1e-6) << "p " << p << " s " << s << " x " << x << " brute " << best_v;
    }
  }
}

}  // namespace
}  // namespace mend::streaming::solvers
