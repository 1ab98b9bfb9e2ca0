// WindowSolver: the one interface every window completion method implements
// (matrix methods, tensor methods, baselines).
//
// A problem is a window of F frames and M markers in the library's one data
// convention (STYLE.md): X is F x 3M, frame-major, marker-interleaved x y z,
// millimetres; `observed` is F x M, true where the marker was seen. Values under
// a false mask entry are unspecified and must not be read by a solver (they may
// be anything, including garbage; they are never NaN by library convention,
// but solvers must not rely on that either).
//
// Contract of WindowSolver::Solve (enforced by the base class for every
// solver, so a method cannot break it):
//   * Shape errors (mask not F x M, X not F x 3M, a NaN/inf under a true mask
//     entry, a bad skeleton index, a warm start of the wrong shape) are an
//     InvalidArgument Status; nothing else is an error.
//   * The completed window has the shape of X and contains no NaN or inf.
//     Observed entries are equal to the input bit for bit, except entries the
//     solver reports in SolveSummary::overridden (only the robust method, and
//     only when its options allow it).
//   * A solver that fails numerically (NaN, divergence) returns the input with
//     the gaps filled by linear interpolation (held at the window edges) and
//     says so: termination kDiverged / kNumericalFailure, fallback_used = true.
//   * A window with no observed entry at all returns zeros and kNoData; a
//     window with nothing missing returns X and kNothingMissing.
//   * A solver that stopped on its iteration cap says kMaxIterations and
//     converged = false; its output is still the best iterate (usable).
//
// Thread safety: Solve is const and touches nothing but its arguments, so one
// solver object may serve several threads. No clock, no logging, no I/O.
#ifndef MEND_STREAMING_SOLVERS_WINDOW_SOLVER_H_
#define MEND_STREAMING_SOLVERS_WINDOW_SOLVER_H_

#include <span>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::streaming::solvers {

// Optional starting point from a previous solve (streaming re-anchoring, a
// lambda path, an outer iteration of a decorator). Every part may be empty.
struct WarmStart {
  // A previous completion of the same window shape (F x 3M), in the same frame
  // of reference as the problem's X. Solvers use it as the initial value of the
  // missing entries; observed entries always come from X.
  Eigen::MatrixXd completed_mm;
  // A previous model as factors: completed ~= column_mean + left * right^T with
  // left F x r and right 3M x r (right orthonormal when it came from an SVD).
  // Solvers that work with a basis may start from `right`; F may differ from
  // the problem's frame count when only `right` is meant (then left is empty).
  Eigen::RowVectorXd column_mean;  // 1 x 3M or empty
  Eigen::MatrixXd left;            // F x r or empty
  Eigen::MatrixXd right;           // 3M x r or empty
  bool empty() const { return completed_mm.size() == 0 && right.size() == 0; }
};

// The input of one solve. Holds references: the caller keeps X, the mask, the
// skeleton and the warm start alive for the duration of Solve.
struct WindowProblem {
  WindowProblem(const Eigen::MatrixXd& x_mm, const Mask& mask) : positions_mm(x_mm), observed(mask) {}
  const Eigen::MatrixXd& positions_mm;  // F x 3M
  const Mask& observed;                 // F x M
  std::span<const Bone> skeleton;       // optional; length_mm 0 = estimate from the window
  const WarmStart* warm_start = nullptr;  // optional

  int frame_count() const { return static_cast<int>(positions_mm.rows()); }
  int marker_count() const { return static_cast<int>(observed.cols()); }
};

enum class Termination {
  kConverged = 0,      // the stopping test passed
  kMaxIterations,      // iteration cap reached first; best iterate returned
  kDiverged,           // the objective or iterate grew without bound; fallback returned
  kNumericalFailure,   // NaN/inf or a failed decomposition; fallback returned
  kNoData,             // nothing observed in the window; zeros returned
  kNothingMissing,     // nothing to fill (and nothing overridden); X returned
  kNotRun,             // summary of a solve that never happened
};
const char* TerminationName(Termination t);

struct SolveSummary {
  std::string solver;           // the name it was made under ("svt", "rigid+soft_impute")
  Termination termination = Termination::kNotRun;
  bool converged = false;       // kConverged, kNothingMissing (trivially)
  int iterations = 0;           // inner iterations, summed over a path or outer loop
  double final_residual = 0.0;  // solver-specific, documented per solver; usually the
                                // relative change ||X_k - X_{k-1}||_F / ||X_k||_F
  double objective = 0.0;       // final objective value when the method has one, else 0
  int rank = 0;                 // rank of the final low-rank model (0 if none)
  bool fallback_used = false;   // the output is the interpolation fallback
  // F x M, true where an observed entry was replaced (robust method only);
  // empty (0 x 0) for every other solver.
  Mask overridden;
  std::string notes;            // free text for a human ("rank 12 of 123; rigid: 3 passes")
};

struct WindowSolution {
  Eigen::MatrixXd completed_mm;  // F x 3M, no NaN
  SolveSummary summary;
};

class WindowSolver {
 public:
  virtual ~WindowSolver() = default;

  // The name it is registered under (see registry.h).
  virtual std::string name() const = 0;

  // True only for a solver configured to replace observed entries (robust
  // completion with overriding enabled). Such a solver also runs on windows
  // with nothing missing. Decorators forward it.
  virtual bool may_override_observed() const { return false; }

  // Validates the problem, handles the trivial cases, runs SolveImpl, then
  // enforces the contract above (observed entries restored bit for bit unless
  // overridden, NaN -> fallback).
  Result<WindowSolution> Solve(const WindowProblem& problem) const;

 protected:
  // Called only with a valid problem that has at least one observed and one
  // missing entry (or, for may_override_observed() solvers, nothing missing). Fills `out->completed_mm` (F x 3M) and the summary fields it
  // knows (termination, iterations, residual, rank, notes, overridden).
  // Need not copy observed entries back nor check for NaN: Solve does both.
  // May return a non-OK Status for internal errors only (it becomes the
  // fallback with kNumericalFailure and the message in notes).
  virtual Status SolveImpl(const WindowProblem& problem, WindowSolution* out) const = 0;
};

// ---- Helpers shared by all solvers (window_solver.cc) ----

// Checks shapes, finite observed values and skeleton indices.
Status ValidateProblem(const WindowProblem& problem);

// Each missing coordinate filled by linear interpolation in time between the
// nearest observed frames of the same marker, held constant before the first
// and after the last observation. A marker never observed in the window is
// placed at the centroid of the markers observed in that frame (or of the
// window if none is). Observed entries are copied. O(F * M). Never NaN.
Eigen::MatrixXd InterpolateGaps(const Eigen::MatrixXd& x_mm, const Mask& observed);

// Copies the observed entries of `source` into `*target` (same shape).
void RestoreObserved(const Eigen::MatrixXd& source, const Mask& observed, Eigen::MatrixXd* target);

// F x 3M coordinate mask (each marker flag repeated for x y z), as doubles 1/0.
Eigen::MatrixXd CoordinateWeights(const Mask& observed);

// The relative change ||a - b||_F / max(||b||_F, tiny).
double RelativeChange(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b);

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_WINDOW_SOLVER_H_
