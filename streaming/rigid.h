// Rigid alignment of marker sets (weighted Kabsch / orthogonal Procrustes).
//
// Given points p_i and q_i (3 x n) and weights w_i >= 0, finds the rotation R
// (det +1) and translation t minimising sum_i w_i |R p_i + t - q_i|^2:
//   centroids  pc = sum w p / sum w,  qc = sum w q / sum w
//   H = sum_i w_i (p_i - pc)(q_i - qc)^T = U S V^T
//   R = V diag(1, 1, sign det(V U^T)) U^T,  t = qc - R pc
// Used to remove the global rigid motion of a body before a low-rank step
// (survey Sec. 3.2: a turning or travelling body is not low rank until its
// frames share a reference frame), and by the local marker models.
// Cost: O(n) plus the rotation from H, by the eigenvectors of H^T H (a 3 x 3
// SVD only where the points are nearly on a line; see rigid.cc). No heap
// allocation. Thread safe (pure).
#ifndef MEND_STREAMING_RIGID_H_
#define MEND_STREAMING_RIGID_H_

#include <Eigen/Core>

namespace mend::streaming {

struct RigidTransform {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d Apply(const Eigen::Vector3d& p) const { return rotation * p + translation; }
  Eigen::Vector3d ApplyInverse(const Eigen::Vector3d& q) const {
    return rotation.transpose() * (q - translation);
  }
  RigidTransform Inverse() const;
};

// Aligns `from` onto `to` (both 3 x n). With fewer than 3 points of positive
// weight the rotation is the identity and only the translation is fitted (and
// with none, the identity is returned). `weights` may be empty (all 1).
RigidTransform FitRigid(const Eigen::Matrix3Xd& from, const Eigen::Matrix3Xd& to,
                        const Eigen::VectorXd& weights = Eigen::VectorXd());

}  // namespace mend::streaming

#endif  // MEND_STREAMING_RIGID_H_
