// FitRigid against the Kabsch solution by SVD (survey Sec. 3.2's alignment):
// the closed-form rotation of rigid.cc must give the same rotation on any
// point set, including nearly flat ones, ones where noise makes det H < 0,
// half turns, and nearly collinear ones (where it hands over to the SVD).
#include "streaming/rigid.h"

#include <gtest/gtest.h>

#include <random>

#include <Eigen/Geometry>
#include <Eigen/SVD>

namespace mend::streaming {
namespace {

// The textbook weighted Kabsch rotation by a Jacobi SVD.
Eigen::Matrix3d ReferenceRotation(const Eigen::Matrix3Xd& from, const Eigen::Matrix3Xd& to,
                                  const Eigen::VectorXd& w) {
  const Eigen::Vector3d pc = from * w / w.sum(), qc = to * w / w.sum();
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < from.cols(); ++i)
    if (w(i) > 0) h += w(i) * (from.col(i) - pc) * (to.col(i) - qc).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) d(2, 2) = -1.0;
  return svd.matrixV() * d * svd.matrixU().transpose();
}

Eigen::Matrix3d RandomRotation(std::mt19937* rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Quaterniond q(g(*rng), g(*rng), g(*rng), g(*rng));
  return q.normalized().toRotationMatrix();
}

void ExpectProperRotation(const Eigen::Matrix3d& r) {
  EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
}

TEST(FitRigid, RecoversAKnownMotionExactly) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-200.0, 200.0);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 3 + trial % 8;
    Eigen::Matrix3Xd from(3, n);
    for (int i = 0; i < n; ++i) from.col(i) = Eigen::Vector3d(u(rng), u(rng), u(rng));
    const Eigen::Matrix3d r = RandomRotation(&rng);
    const Eigen::Vector3d t(u(rng) * 10, u(rng) * 10, u(rng) * 10);
    const Eigen::Matrix3Xd to = (r * from).colwise() + t;
    const RigidTransform fit = FitRigid(from, to);
    ExpectProperRotation(fit.rotation);
    EXPECT_LT((fit.rotation - r).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    EXPECT_LT((fit.translation - t).cwiseAbs().maxCoeff(), 1e-6) << "trial " << trial;
  }
}

TEST(FitRigid, MatchesTheSvdSolutionOnNoisyFlatAndWeightedSets) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-150.0, 150.0);
  std::normal_distribution<double> noise(0.0, 1.0);
  int reflections = 0;  // sets where the unconstrained optimum is a reflection (det H < 0)
  for (int trial = 0; trial < 2000; ++trial) {
    const int n = 3 + trial % 6;
    // Flatness from a cube to a sheet 0.01 mm thick, and noise up to 20 mm:
    // H's smallest singular value from comparable to the others to nothing,
    // and of either sign of det H.
    const double depth = std::pow(10.0, -2.0 + 4.0 * (trial % 7) / 6.0);
    const double sigma = (trial % 5) * 5.0;
    Eigen::Matrix3Xd from(3, n), to(3, n);
    for (int i = 0; i < n; ++i) from.col(i) = Eigen::Vector3d(u(rng), u(rng), u(rng) * depth / 150.0);
    const Eigen::Matrix3d r = RandomRotation(&rng);
    for (int i = 0; i < n; ++i)
      to.col(i) = r * from.col(i) + Eigen::Vector3d(noise(rng), noise(rng), noise(rng)) * sigma;
    Eigen::VectorXd w = Eigen::VectorXd::Ones(n);
    if (trial % 3 == 1)
      for (int i = 0; i < n; ++i) w(i) = 0.1 + (i % 4);
    const Eigen::Vector3d pc = from * w / w.sum(), qc = to * w / w.sum();
    Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
    for (int i = 0; i < n; ++i) h += w(i) * (from.col(i) - pc) * (to.col(i) - qc).transpose();
    reflections += h.determinant() < 0 ? 1 : 0;
    const RigidTransform fit = trial % 3 == 1 ? FitRigid(from, to, w) : FitRigid(from, to);
    ExpectProperRotation(fit.rotation);
    EXPECT_LT((fit.rotation - ReferenceRotation(from, to, w)).cwiseAbs().maxCoeff(), 1e-7)
        << "trial " << trial << " depth " << depth << " sigma " << sigma;
  }
  EXPECT_GT(reflections, 50);  // the det H < 0 branch was exercised
}

TEST(FitRigid, HalfTurnsAndNearlyCollinearSets) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-100.0, 100.0);
  for (int trial = 0; trial < 300; ++trial) {
    const int n = 4;
    Eigen::Matrix3Xd from(3, n);
    // Every third set lies within 1e-6 of its spread from a line.
    const double off = trial % 3 == 0 ? 1e-4 : 50.0;
    for (int i = 0; i < n; ++i) {
      const double s = u(rng);
      from.col(i) = Eigen::Vector3d(s, 0.3 * s + off * u(rng) / 100.0, -0.5 * s + off * u(rng) / 100.0);
    }
    Eigen::Vector3d axis(u(rng), u(rng), u(rng));
    const double angle = trial % 2 == 0 ? M_PI : u(rng) / 100.0 * M_PI;
    const Eigen::Matrix3d r = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
    const Eigen::Matrix3Xd to = r * from;
    const RigidTransform fit = FitRigid(from, to);
    ExpectProperRotation(fit.rotation);
    // Whatever the turn about a near line, the points themselves are mapped.
    EXPECT_LT((fit.rotation * from + fit.translation.replicate(1, n) - to).cwiseAbs().maxCoeff(), 1e-6)
        << "trial " << trial;
    if (off > 1) {
      EXPECT_LT((fit.rotation - r).cwiseAbs().maxCoeff(), 1e-9) << "trial " << trial;
    }
  }
}

TEST(FitRigid, FewerThanThreeWeightedPointsFitTheTranslationOnly) {
  Eigen::Matrix3Xd from(3, 4), to(3, 4);
  from << 0, 100, 0, 0, 0, 0, 100, 0, 0, 0, 0, 100;
  const Eigen::Matrix3d r = Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  to = (r * from).colwise() + Eigen::Vector3d(5, 6, 7);
  Eigen::VectorXd w(4);
  w << 1, 1, 0, 0;
  const RigidTransform fit = FitRigid(from, to, w);
  EXPECT_TRUE(fit.rotation.isIdentity());
  const Eigen::Vector3d expect = (to.col(0) + to.col(1) - from.col(0) - from.col(1)) / 2;
  EXPECT_LT((fit.translation - expect).norm(), 1e-12);
  EXPECT_TRUE(FitRigid(Eigen::Matrix3Xd(3, 0), Eigen::Matrix3Xd(3, 0)).rotation.isIdentity());
}

}  // namespace
}  // namespace mend::streaming
