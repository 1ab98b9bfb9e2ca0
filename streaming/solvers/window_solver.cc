#include "streaming/solvers/window_solver.h"

#include <cmath>
#include <limits>

namespace mend::streaming::solvers {

const char* TerminationName(Termination t) {
  switch (t) {
    case Termination::kConverged: return "converged";
    case Termination::kMaxIterations: return "max_iterations";
    case Termination::kDiverged: return "diverged";
    case Termination::kNumericalFailure: return "numerical_failure";
    case Termination::kNoData: return "no_data";
    case Termination::kNothingMissing: return "nothing_missing";
    case Termination::kNotRun: return "not_run";
  }
  return "unknown";
}

Status ValidateProblem(const WindowProblem& p) {
  const Eigen::Index frames = p.positions_mm.rows();
  const Eigen::Index markers = p.observed.cols();
  if (p.observed.rows() != frames) {
    return Status::InvalidArgument("window solver: mask has " + std::to_string(p.observed.rows()) +
                                   " frames but the window has " + std::to_string(frames));
  }
  if (p.positions_mm.cols() != 3 * markers) {
    return Status::InvalidArgument("window solver: window has " + std::to_string(p.positions_mm.cols()) +
                                   " columns, expected 3 x " + std::to_string(markers) + " markers");
  }
  for (Eigen::Index f = 0; f < frames; ++f) {
    for (Eigen::Index m = 0; m < markers; ++m) {
      if (!p.observed(f, m)) continue;
      for (int c = 0; c < 3; ++c) {
        if (!std::isfinite(p.positions_mm(f, 3 * m + c))) {
          return Status::InvalidArgument("window solver: observed marker " + std::to_string(m) +
                                         " at frame " + std::to_string(f) + " is not finite");
        }
      }
    }
  }
  for (size_t i = 0; i < p.skeleton.size(); ++i) {
    const Bone& b = p.skeleton[i];
    if (b.a < 0 || b.b < 0 || b.a >= markers || b.b >= markers || b.a == b.b) {
      return Status::InvalidArgument("window solver: bone " + std::to_string(i) + " (" + std::to_string(b.a) +
                                     "," + std::to_string(b.b) + ") is not a pair of distinct markers of " +
                                     std::to_string(markers));
    }
    if (!std::isfinite(b.length_mm) || b.length_mm < 0) {
      return Status::InvalidArgument("window solver: bone " + std::to_string(i) + " has a bad length");
    }
  }
  if (p.warm_start != nullptr) {
    const WarmStart& w = *p.warm_start;
    if (w.completed_mm.size() != 0 &&
        (w.completed_mm.rows() != frames || w.completed_mm.cols() != 3 * markers)) {
      return Status::InvalidArgument("window solver: warm start completion is " +
                                     std::to_string(w.completed_mm.rows()) + " x " +
                                     std::to_string(w.completed_mm.cols()) + ", expected the window's shape");
    }
    if (w.completed_mm.size() != 0 && !w.completed_mm.allFinite()) {
      return Status::InvalidArgument("window solver: warm start completion is not finite");
    }
    if (w.right.size() != 0 && (w.right.rows() != 3 * markers || !w.right.allFinite())) {
      return Status::InvalidArgument("window solver: warm start basis must be 3M x r and finite");
    }
    if (w.column_mean.size() != 0 && w.column_mean.size() != 3 * markers) {
      return Status::InvalidArgument("window solver: warm start mean must have 3M entries");
    }
    if (w.left.size() != 0 && (w.left.rows() != frames || w.left.cols() != w.right.cols())) {
      return Status::InvalidArgument("window solver: warm start factors do not match (left F x r, right 3M x r)");
    }
  }
  return Status::Ok();
}

Eigen::MatrixXd InterpolateGaps(const Eigen::MatrixXd& x, const Mask& observed) {
  const int frames = static_cast<int>(x.rows());
  const int markers = static_cast<int>(observed.cols());
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(frames, 3 * markers);
  std::vector<int> never;
  for (int m = 0; m < markers; ++m) {
    int prev = -1;
    for (int f = 0; f < frames; ++f) {
      if (!observed(f, m)) continue;
      out.block(f, 3 * m, 1, 3) = x.block(f, 3 * m, 1, 3);
      if (prev < 0) {
        for (int g = 0; g < f; ++g) out.block(g, 3 * m, 1, 3) = x.block(f, 3 * m, 1, 3);
      } else if (f - prev > 1) {
        const double span = f - prev;
        for (int g = prev + 1; g < f; ++g) {
          const double t = (g - prev) / span;
          out.block(g, 3 * m, 1, 3) = (1.0 - t) * x.block(prev, 3 * m, 1, 3) + t * x.block(f, 3 * m, 1, 3);
        }
      }
      prev = f;
    }
    if (prev < 0) {
      never.push_back(m);
    } else {
      for (int g = prev + 1; g < frames; ++g) out.block(g, 3 * m, 1, 3) = x.block(prev, 3 * m, 1, 3);
    }
  }
  if (!never.empty()) {
    Eigen::Vector3d window_sum = Eigen::Vector3d::Zero();
    double window_count = 0;
    Eigen::MatrixXd centroid(frames, 3);
    Eigen::VectorXd count(frames);
    for (int f = 0; f < frames; ++f) {
      Eigen::Vector3d s = Eigen::Vector3d::Zero();
      int n = 0;
      for (int m = 0; m < markers; ++m) {
        if (!observed(f, m)) continue;
        s += x.block(f, 3 * m, 1, 3).transpose();
        ++n;
      }
      centroid.row(f) = n ? Eigen::RowVector3d((s / n).transpose()) : Eigen::RowVector3d::Zero();
      count(f) = n;
      window_sum += s;
      window_count += n;
    }
    const Eigen::RowVector3d window_centroid =
        window_count > 0 ? Eigen::RowVector3d((window_sum / window_count).transpose()) : Eigen::RowVector3d::Zero();
    for (int m : never) {
      for (int f = 0; f < frames; ++f) {
        out.block(f, 3 * m, 1, 3) = count(f) > 0 ? Eigen::RowVector3d(centroid.row(f)) : window_centroid;
      }
    }
  }
  return out;
}

void RestoreObserved(const Eigen::MatrixXd& source, const Mask& observed, Eigen::MatrixXd* target) {
  for (Eigen::Index m = 0; m < observed.cols(); ++m) {
    for (Eigen::Index f = 0; f < observed.rows(); ++f) {
      if (!observed(f, m)) continue;
      for (int c = 0; c < 3; ++c) (*target)(f, 3 * m + c) = source(f, 3 * m + c);
    }
  }
}

Eigen::MatrixXd CoordinateWeights(const Mask& observed) {
  Eigen::MatrixXd w(observed.rows(), 3 * observed.cols());
  for (Eigen::Index m = 0; m < observed.cols(); ++m) {
    for (Eigen::Index f = 0; f < observed.rows(); ++f) {
      const double v = observed(f, m) ? 1.0 : 0.0;
      w(f, 3 * m) = v;
      w(f, 3 * m + 1) = v;
      w(f, 3 * m + 2) = v;
    }
  }
  return w;
}

double RelativeChange(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  const double denom = std::max(b.norm(), std::numeric_limits<double>::min());
  return (a - b).norm() / denom;
}

Result<WindowSolution> WindowSolver::Solve(const WindowProblem& problem) const {
  if (Status s = ValidateProblem(problem); !s.ok()) return s;
  WindowSolution out;
  out.summary.solver = name();
  const Eigen::Index observed_count = problem.observed.count();
  if (observed_count == 0) {
    out.completed_mm = Eigen::MatrixXd::Zero(problem.positions_mm.rows(), problem.positions_mm.cols());
    out.summary.termination = Termination::kNoData;
    out.summary.notes = "nothing observed in the window";
    return out;
  }
  // A solver that may override observed entries (robust) runs even when
  // nothing is missing: spikes in complete data are its business.
  const bool nothing_missing = observed_count == problem.observed.size();
  if (nothing_missing && !may_override_observed()) {
    out.completed_mm = problem.positions_mm;
    out.summary.termination = Termination::kNothingMissing;
    out.summary.converged = true;
    return out;
  }
  Status status = SolveImpl(problem, &out);
  const bool shape_ok = out.completed_mm.rows() == problem.positions_mm.rows() &&
                        out.completed_mm.cols() == problem.positions_mm.cols();
  if (!status.ok() || !shape_ok || !out.completed_mm.allFinite()) {
    const std::string why = !status.ok() ? status.message()
                            : !shape_ok  ? std::string("solver returned a window of the wrong shape")
                                         : std::string("solver produced non-finite values");
    out.completed_mm = InterpolateGaps(problem.positions_mm, problem.observed);
    if (out.summary.termination != Termination::kDiverged) out.summary.termination = Termination::kNumericalFailure;
    out.summary.converged = false;
    out.summary.fallback_used = true;
    out.summary.overridden = Mask();
    out.summary.notes += (out.summary.notes.empty() ? "" : "; ") + why + "; gaps filled by linear interpolation";
    return out;
  }
  if (out.summary.termination == Termination::kDiverged && !out.summary.fallback_used) {
    out.completed_mm = InterpolateGaps(problem.positions_mm, problem.observed);
    out.summary.fallback_used = true;
    out.summary.converged = false;
    out.summary.overridden = Mask();
    out.summary.notes += (out.summary.notes.empty() ? "" : "; ") + std::string("diverged; gaps filled by linear interpolation");
    return out;
  }
  // Observed entries back bit for bit, except the ones the solver overrode.
  const bool has_override = out.summary.overridden.rows() == problem.observed.rows() &&
                            out.summary.overridden.cols() == problem.observed.cols();
  if (has_override) {
    const Mask keep = problem.observed && !out.summary.overridden;
    RestoreObserved(problem.positions_mm, keep, &out.completed_mm);
  } else {
    out.summary.overridden = Mask();
    RestoreObserved(problem.positions_mm, problem.observed, &out.completed_mm);
  }
  if (nothing_missing && (!has_override || out.summary.overridden.count() == 0)) {
    out.summary.termination = Termination::kNothingMissing;
  }
  if (out.summary.termination == Termination::kConverged || out.summary.termination == Termination::kNothingMissing) {
    out.summary.converged = true;
  }
  return out;
}

}  // namespace mend::streaming::solvers
