// Spectral shrinkage for tall-thin windows: the one SVD every matrix method uses.
//
// A window is F x n with n = 3M <= ~250 and F from 240 (a streaming window) to
// a few thousand (a whole recording). A full SVD of A costs O(F n^2) with a
// large constant; the same spectrum comes from the small Gram matrix:
//   G = A^T A = V S^2 V^T            (n x n, symmetric eigen-decomposition)
//   A = U S V^T,  U = A V S^-1
// and any spectral map X = U phi(S) V^T is applied without forming U:
//   X = A V diag(phi(s_i) / s_i) V^T                                   (*)
// (or, when F < n, with A A^T = U S^2 U^T and X = U diag(phi/s) U^T A).
// Cost: one rank-n update (F n^2), an n x n eigen-decomposition (n^3), one
// product (F n^2); for the 3990 x 123 HDM recording ~15 ms. The Gram matrix
// squares the condition number, so singular values below ~1e-8 sigma_1 are
// not resolved; every shrinkage used here sets those to zero anyway (they are
// below any threshold a solver uses). A randomized SVD would not pay: n is
// already small enough that the exact Gram route is cheaper than one
// randomized range finder with oversampling.
//
// Shrinkage maps (survey Sec. 5, 8.2):
//   soft threshold  phi(s) = (s - tau)_+                      Eq. 40 (SVT, soft-impute)
//   truncated       phi(s_i) = s_i for i <= r, (s_i - tau)_+  Eq. 16 (prox of TNN)
//   GST             phi(s) = argmin_x 1/2 (x - s)^2 + lambda w x^p   (Sec. 5.2,
//                   generalized soft thresholding of Zuo et al. 2013)
//   hard rank r     phi(s_i) = s_i for i <= r, else 0
#ifndef MEND_STREAMING_SOLVERS_SPECTRAL_H_
#define MEND_STREAMING_SOLVERS_SPECTRAL_H_

#include <functional>

#include <Eigen/Core>

namespace mend::streaming::solvers {

// Singular values (descending) and right/left singular vectors of A.
struct ThinSvd {
  Eigen::VectorXd singular_values;  // min(F, n), descending, >= 0
  Eigen::MatrixXd v;                // n x k right singular vectors (columns), k = min(F, n)
  Eigen::MatrixXd u;                // F x k left singular vectors; only when asked for
};

// Thin SVD by the Gram route. `with_u` computes U = A V S^-1 for singular
// values above 1e-12 sigma_1 (zero columns otherwise).
ThinSvd GramSvd(const Eigen::MatrixXd& a, bool with_u = false);

// phi(s_i, i) -> shrunk singular value (0 <= phi <= s expected, not required).
using SpectralMap = std::function<double(double s, int index)>;

// Applies X = U phi(S) V^T by (*). Returns the shrunk matrix; `*singular_values`
// (optional) receives the singular values of A (descending) and `*rank` the
// number of phi(s_i) > 0.
Eigen::MatrixXd ApplySpectralMap(const Eigen::MatrixXd& a, const SpectralMap& phi,
                                 Eigen::VectorXd* singular_values = nullptr, int* rank = nullptr);

// The scalar GST: argmin_{x >= 0} 1/2 (x - s)^2 + lambda x^p for 0 < p <= 1
// (p = 1 is the soft threshold). Threshold
//   tau = (2 lambda (1-p))^(1/(2-p)) + lambda p (2 lambda (1-p))^((p-1)/(2-p)),
// below it 0; above it the fixed point x <- s - lambda p x^(p-1) from x = s
// (`iterations` steps; 10 reach 1e-10 relative on the shapes seen here).
double GeneralizedSoftThreshold(double s, double lambda, double p, int iterations = 10);

// c_p with tau_p(lambda) = c_p lambda^(1/(2-p)) (1 for p = 1): so a penalty
// weight (t / c_p)^(2-p) zeroes exactly the singular values below t.
double SchattenThresholdConstant(double p);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_SPECTRAL_H_
