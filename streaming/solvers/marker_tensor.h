// The marker tensor (survey Sec. 3.3): a window X (F x 3M, frame-major,
// marker-interleaved) read as the third-order tensor T in R^{F x M x 3} with
// T(f, m, c) = X(f, 3m + c). X itself is the mode-1 (time) unfolding T_(1),
// whose columns are ordered (m, c) -> 3m + c. These helpers compute mode-n
// products (survey Sec. 3.1, T x_n U) on that layout without forming the
// other unfoldings, for the CP and Tucker solvers.
//
// A matrix "in (I2, I3) layout" has rows of anything and I2 * I3 columns,
// column i2 * I3 + i3 holding entry (i2, i3) of modes 2 and 3.
//
// Cost: ModeProduct3 O(rows * I2 * I3 * J3), ModeProduct2 O(rows * I2 * J2 * I3).
// Pure functions, thread safe.
#ifndef MEND_STREAMING_SOLVERS_MARKER_TENSOR_H_
#define MEND_STREAMING_SOLVERS_MARKER_TENSOR_H_

#include <cstdint>

#include <Eigen/Core>

#include "streaming/solvers/window_solver.h"

namespace mend::streaming::solvers {

// The starting point of an EM-style tensor solve: the window with its missing
// entries filled from the warm start's completion when there is one, else by
// linear interpolation in time (InterpolateGaps), and the F x 3M 0/1 mask of
// observed coordinates.
struct FilledWindow {
  Eigen::MatrixXd x_mm;      // F x 3M, observed entries = the problem's
  Eigen::MatrixXd observed;  // F x 3M, 1 observed, 0 missing
};
FilledWindow FillForStart(const WindowProblem& problem);

// Replaces the missing entries of *x by those of `model` (mask 1 = observed).
void ImputeMissing(const Eigen::MatrixXd& model, const Eigen::MatrixXd& observed, Eigen::MatrixXd* x);

// Deterministic uniform numbers in [-1, 1) (std::mt19937_64, whose output the
// standard fixes; no implementation-defined distribution), for initialisation.
Eigen::MatrixXd SeededUniform(Eigen::Index rows, Eigen::Index cols, uint64_t seed);

// x in (i2, i3) layout; u3 is J3 x I3. Returns x x_3 u3 in (i2, J3) layout.
Eigen::MatrixXd ModeProduct3(const Eigen::MatrixXd& x, Eigen::Index i2, const Eigen::MatrixXd& u3);

// x in (I2, i3) layout; u2 is J2 x I2. Returns x x_2 u2 in (J2, i3) layout.
Eigen::MatrixXd ModeProduct2(const Eigen::MatrixXd& x, Eigen::Index i3, const Eigen::MatrixXd& u2);

// Leading `rank` eigenvectors (columns, by decreasing eigenvalue) of the
// symmetric matrix `gram`, and optionally its eigenvalues (decreasing).
Eigen::MatrixXd LeadingEigenvectors(const Eigen::MatrixXd& gram, Eigen::Index rank,
                                    Eigen::VectorXd* eigenvalues = nullptr);

// Mode-2 (markers) and mode-3 (coordinates) Gram matrices T_(n) T_(n)^T of the
// tensor whose mode-1 unfolding is x (F x 3M), from its column Gram x^T x.
Eigen::MatrixXd MarkerGram(const Eigen::MatrixXd& column_gram);      // M x M
Eigen::MatrixXd CoordinateGram(const Eigen::MatrixXd& column_gram);  // 3 x 3

// Smallest r whose leading eigenvalues (decreasing, >= 0) hold `energy` of
// their sum; at least 1, at most `cap` (and the count).
int RankForEnergy(const Eigen::VectorXd& eigenvalues, double energy, int cap);

// The orthonormal polar factor U V^T of a (rows >= cols, thin SVD).
Eigen::MatrixXd PolarFactor(const Eigen::MatrixXd& a);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_MARKER_TENSOR_H_
