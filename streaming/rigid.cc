#include "streaming/rigid.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <Eigen/SVD>

namespace mend::streaming {

RigidTransform RigidTransform::Inverse() const {
  RigidTransform inv;
  inv.rotation = rotation.transpose();
  inv.translation = -(inv.rotation * translation);
  return inv;
}

namespace {

// The rotation of the weighted Kabsch problem from the cross-covariance
// h = U S V^T: R = V diag(1, 1, d) U^T, d = sign det(V U^T). Computed from
// the eigenvectors of h^T h = V S^2 V^T (Eigen's iterative 3 x 3 symmetric
// solver: a whole fit costs about half what it did with a Jacobi SVD; the
// closed-form one, computeDirect, missed the SVD's rotation by up to 3e-3
// where two singular values are close): with v1, v2 the right singular
// vectors of the two largest singular values s1 >= s2, u_i = h v_i / s_i,
//   R = v1 u1^T + v2 u2^T + (v1 x v2)(u1 x u2)^T,
// which is the Kabsch rotation whatever the sign of det h: the third pair
// of the SVD is +-(v1 x v2) and +-(u1 x u2), and d is the product of those
// signs, so the third term is the same. v2's rounding error is about
// eps s1^2 / s2^2, so where s2^2 < 1e-8 s1^2 (the points within 1e-4 of
// their spread from a line, about which the turn is barely determined) the
// Jacobi SVD decides, as it did for every fit before.
Eigen::Matrix3d KabschRotation(const Eigen::Matrix3d& h) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.compute(h.transpose() * h);  // eigenvalues ascending
  const double l1 = eig.eigenvalues()(2), l2 = eig.eigenvalues()(1);
  if (eig.info() == Eigen::Success && l1 > 0 && l2 > 1e-8 * l1) {
    const Eigen::Vector3d v1 = eig.eigenvectors().col(2).normalized();
    Eigen::Vector3d v2 = eig.eigenvectors().col(1);
    v2 = (v2 - v1.dot(v2) * v1).normalized();
    const Eigen::Vector3d u1 = (h * v1).normalized();
    Eigen::Vector3d u2 = h * v2;
    u2 = (u2 - u1.dot(u2) * u1).normalized();
    if (u1.allFinite() && u2.allFinite() && v2.allFinite())
      return v1 * u1.transpose() + v2 * u2.transpose() + v1.cross(v2) * u1.cross(u2).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) d(2, 2) = -1.0;
  return svd.matrixV() * d * svd.matrixU().transpose();
}

}  // namespace

RigidTransform FitRigid(const Eigen::Matrix3Xd& from, const Eigen::Matrix3Xd& to,
                        const Eigen::VectorXd& weights) {
  RigidTransform out;
  const Eigen::Index n = from.cols();
  if (n == 0 || to.cols() != n) return out;
  const bool weighted = weights.size() == n;
  auto w = [&](Eigen::Index i) { return weighted ? weights(i) : 1.0; };
  double total = 0;
  Eigen::Vector3d ps = Eigen::Vector3d::Zero(), qs = Eigen::Vector3d::Zero();
  int positive = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    total += w(i);
    ps += w(i) * from.col(i);
    qs += w(i) * to.col(i);
    positive += w(i) > 0 ? 1 : 0;
  }
  if (!(total > 0)) return out;
  const Eigen::Vector3d pc = ps / total;
  const Eigen::Vector3d qc = qs / total;
  if (positive < 3) {
    out.translation = qc - pc;
    return out;
  }
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (w(i) <= 0) continue;
    h += w(i) * (from.col(i) - pc) * (to.col(i) - qc).transpose();
  }
  out.rotation = KabschRotation(h);
  out.translation = qc - out.rotation * pc;
  return out;
}

}  // namespace mend::streaming
