// Seeded synthetic windows with known answers for the window-solver tests.
#ifndef MEND_TESTS_STREAMING_SOLVER_TEST_UTIL_H_
#define MEND_TESTS_STREAMING_SOLVER_TEST_UTIL_H_

#include <cmath>
#include <random>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "streaming/motion.h"

namespace mend::streaming::testing {

// frames x 3M, exactly of rank `rank` after removing the column mean: smooth
// time courses (sums of sinusoids) times random spatial patterns, on a mean
// pose of markers spread over ~1 m, amplitudes ~100 mm.
inline Eigen::MatrixXd LowRankWindow(int frames, int markers, int rank, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  Eigen::MatrixXd time(frames, rank);
  for (int k = 0; k < rank; ++k) {
    const double f1 = 0.2 + 2.0 * uniform(rng), f2 = 0.1 + 3.0 * uniform(rng);
    const double p1 = 6.28 * uniform(rng), p2 = 6.28 * uniform(rng);
    for (int f = 0; f < frames; ++f) {
      const double t = f / 120.0;
      time(f, k) = std::sin(6.283 * f1 * t + p1) + 0.5 * std::cos(6.283 * f2 * t + p2);
    }
  }
  Eigen::MatrixXd space(rank, 3 * markers);
  for (int i = 0; i < space.size(); ++i) space(i) = 50.0 * normal(rng);
  Eigen::RowVectorXd mean(3 * markers);
  for (int i = 0; i < mean.size(); ++i) mean(i) = 500.0 * normal(rng);
  return (time * space).rowwise() + mean;
}

// Cuts gaps of `length` frames into `count` random markers (marker-wise, all
// three coordinates), never the whole column.
inline Mask CutGaps(int frames, int markers, int count, int length, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Mask m = Mask::Constant(frames, markers, true);
  for (int g = 0; g < count; ++g) {
    const int marker = static_cast<int>(rng() % static_cast<uint64_t>(markers));
    const int start = static_cast<int>(rng() % static_cast<uint64_t>(std::max(1, frames - length)));
    for (int f = start; f < std::min(frames, start + length); ++f) m(f, marker) = false;
  }
  return m;
}

// Entry-wise random mask with the given observed fraction (markers share x y z).
inline Mask RandomMask(int frames, int markers, double observed_fraction, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  Mask m(frames, markers);
  for (int f = 0; f < frames; ++f)
    for (int k = 0; k < markers; ++k) m(f, k) = uniform(rng) < observed_fraction;
  return m;
}

// Relative error over the missing entries.
inline double MissingRelativeError(const Eigen::MatrixXd& filled, const Eigen::MatrixXd& truth, const Mask& observed) {
  double num = 0, den = 0;
  const Eigen::RowVectorXd mean = truth.colwise().mean();
  for (int f = 0; f < truth.rows(); ++f)
    for (int k = 0; k < observed.cols(); ++k) {
      if (observed(f, k)) continue;
      for (int c = 0; c < 3; ++c) {
        const double e = filled(f, 3 * k + c) - truth(f, 3 * k + c);
        const double t = truth(f, 3 * k + c) - mean(3 * k + c);
        num += e * e;
        den += t * t;
      }
    }
  return den > 0 ? std::sqrt(num / den) : 0.0;
}

// Mean 3D error (mm) over the missing marker-frames.
inline double MissingMeanError(const Eigen::MatrixXd& filled, const Eigen::MatrixXd& truth, const Mask& observed) {
  double sum = 0;
  int n = 0;
  for (int f = 0; f < truth.rows(); ++f)
    for (int k = 0; k < observed.cols(); ++k) {
      if (observed(f, k)) continue;
      sum += (filled.block(f, 3 * k, 1, 3) - truth.block(f, 3 * k, 1, 3)).norm();
      ++n;
    }
  return n ? sum / n : 0.0;
}

// Applies a different rigid motion to every frame (rotation about a slowly
// turning axis, translation along a path): the rigid decorator must undo it.
inline Eigen::MatrixXd MoveRigidly(const Eigen::MatrixXd& x, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(uniform(rng), uniform(rng), 1.0).normalized();
  Eigen::MatrixXd out(x.rows(), x.cols());
  for (int f = 0; f < x.rows(); ++f) {
    const double angle = 3.0 * f / static_cast<double>(x.rows());  // ~170 degrees over the window
    const Eigen::Matrix3d r = Eigen::AngleAxisd(angle, axis).toRotationMatrix();
    const Eigen::Vector3d t(2.0 * f, 500.0 * std::sin(f / 50.0), 0.0);
    for (int k = 0; k < x.cols() / 3; ++k) {
      out.block(f, 3 * k, 1, 3) = (r * x.block(f, 3 * k, 1, 3).transpose() + t).transpose();
    }
  }
  return out;
}

// Zeroes the unobserved entries (what a caller would pass).
inline Eigen::MatrixXd Hide(const Eigen::MatrixXd& x, const Mask& observed) {
  Eigen::MatrixXd out = x;
  for (int f = 0; f < x.rows(); ++f)
    for (int k = 0; k < observed.cols(); ++k)
      if (!observed(f, k)) out.block(f, 3 * k, 1, 3).setZero();
  return out;
}

}  // namespace mend::streaming::testing

#endif  // MEND_TESTS_STREAMING_SOLVER_TEST_UTIL_H_
