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
#include <vector>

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

// Frames grouped by which markers they miss (only frames missing at least
// one marker), so per-frame least-squares systems can share a factorisation.
struct MissingPattern {
  std::vector<int> missing_markers;
  std::vector<int> frames;
};
std::vector<MissingPattern> GroupFramesByMissing(const Mask& observed);

// For each marker, the frames where it is missing (ascending).
std::vector<std::vector<int>> MissingFramesPerMarker(const Mask& observed);

// Row-wise masked least squares: for every frame f,
//   a_f = argmin_a sum over observed coordinates j of (y(f, j) - a . basis(:, j))^2
//                  + ridge s |a|^2 + rho s |a - prior_f|^2,
// with basis R x 3M, s = trace(basis basis^T) / R and ridge = ridge_relative
// (prior may be null when rho = 0: the Prox-BCD term of survey Alg. 5).
// Complete frames share one factorisation, frames with the same missing
// markers another. Returns F x R. Cost O(F 3M R + patterns * R^3).
Eigen::MatrixXd MaskedRowLeastSquares(const Eigen::MatrixXd& y, const Mask& observed,
                                      const std::vector<MissingPattern>& patterns,
                                      const Eigen::MatrixXd& basis, double ridge_relative,
                                      const Eigen::MatrixXd* prior = nullptr, double rho = 0.0);

// Markers never observed in the window keep their starting values (the
// centroid placement of InterpolateGaps): a low-rank model has nothing to say
// about them. Copies those columns of `start` into *x.
void KeepNeverObserved(const Eigen::MatrixXd& start, const Mask& observed, Eigen::MatrixXd* x);

// The Gram matrix basis_obs basis_obs^T of the observed columns of one
// pattern, from the full Gram (subtracting the missing markers' columns).
Eigen::MatrixXd PatternGram(const Eigen::MatrixXd& full_gram, const Eigen::MatrixXd& basis,
                            const std::vector<int>& missing_markers);

// Column means of `d` over the observed entries (mask 1), 0 for a column
// never observed: the exact least-squares offset of a masked fit.
Eigen::RowVectorXd MaskedColumnMean(const Eigen::MatrixXd& d, const Eigen::MatrixXd& observed);

// Solves (g + (ridge + rho) s I) a = rhs + rho s prior: one least-squares
// block with a Tikhonov ridge and the Prox-BCD term of survey Alg. 5 (prior =
// the block's previous value). `s` is the block's scale, the mean eigenvalue
// of its Gram over ALL frames, so that a row seen in few frames is shrunk
// toward zero rather than fitted to them alone.
Eigen::VectorXd SolveProx(const Eigen::MatrixXd& g, const Eigen::VectorXd& rhs, const Eigen::VectorXd& prior,
                          double s, double ridge, double rho);

// The column Gram (3M x 3M) of the centred window, from the complete frames
// when at least max(30, F / 10) exist (rescaled to F frames), else from all
// frames of `x` (the interpolated start): gaps filled by straight lines would
// otherwise seed ranks and factors with interpolation artefacts.
Eigen::MatrixXd SpatialGram(const Eigen::MatrixXd& x, const Mask& observed);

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
