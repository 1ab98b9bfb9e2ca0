// A synthetic articulated body: rigid segments of markers, each turning and
// moving on its own, for the skeleton and bone-length tests.
#ifndef MEND_TESTS_STREAMING_ARTICULATED_TEST_UTIL_H_
#define MEND_TESTS_STREAMING_ARTICULATED_TEST_UTIL_H_

#include <cmath>
#include <random>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace mend::streaming::testing {

struct Articulated {
  Eigen::MatrixXd x;              // frames x 3M
  std::vector<int> segment_of;    // marker -> segment
};

inline Articulated ArticulatedBody(int frames, int segments, int per_segment, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  Articulated a;
  const int markers = segments * per_segment;
  a.x.resize(frames, 3 * markers);
  for (int s = 0; s < segments; ++s) {
    Eigen::Matrix3Xd shape(3, per_segment);
    for (int i = 0; i < shape.size(); ++i) shape(i) = 80.0 * normal(rng);
    const Eigen::Vector3d axis = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    const Eigen::Vector3d base(400.0 * s, 100.0 * normal(rng), 1000.0);
    const double speed = 0.5 + 0.1 * s, phase = normal(rng);
    for (int f = 0; f < frames; ++f) {
      const double t = f / 120.0;
      const Eigen::Matrix3d r = Eigen::AngleAxisd(2.0 * std::sin(speed * 6.283 * t + phase), axis).toRotationMatrix();
      const Eigen::Vector3d p = base + Eigen::Vector3d(200.0 * std::sin(0.3 * t), 50.0 * std::cos(0.7 * t + s), 0);
      for (int k = 0; k < per_segment; ++k) {
        a.x.block(f, 3 * (s * per_segment + k), 1, 3) = (r * shape.col(k) + p).transpose();
      }
    }
    for (int k = 0; k < per_segment; ++k) a.segment_of.push_back(s);
  }
  return a;
}

}  // namespace mend::streaming::testing

#endif  // MEND_TESTS_STREAMING_ARTICULATED_TEST_UTIL_H_
