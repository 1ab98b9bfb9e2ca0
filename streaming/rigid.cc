#include "streaming/rigid.h"

#include <Eigen/LU>
#include <Eigen/SVD>

namespace mend::streaming {

RigidTransform RigidTransform::Inverse() const {
  RigidTransform inv;
  inv.rotation = rotation.transpose();
  inv.translation = -(inv.rotation * translation);
  return inv;
}

RigidTransform FitRigid(const Eigen::Matrix3Xd& from, const Eigen::Matrix3Xd& to,
                        const Eigen::VectorXd& weights) {
  RigidTransform out;
  const Eigen::Index n = from.cols();
  if (n == 0 || to.cols() != n) return out;
  Eigen::VectorXd w = weights.size() == n ? weights : Eigen::VectorXd::Ones(n);
  const double total = w.sum();
  if (!(total > 0)) return out;
  const Eigen::Vector3d pc = from * w / total;
  const Eigen::Vector3d qc = to * w / total;
  int positive = 0;
  for (Eigen::Index i = 0; i < n; ++i) positive += w(i) > 0 ? 1 : 0;
  if (positive < 3) {
    out.translation = qc - pc;
    return out;
  }
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) {
    if (w(i) <= 0) continue;
    h += w(i) * (from.col(i) - pc) * (to.col(i) - qc).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) d(2, 2) = -1.0;
  out.rotation = svd.matrixV() * d * svd.matrixU().transpose();
  out.translation = qc - out.rotation * pc;
  return out;
}

}  // namespace mend::streaming
