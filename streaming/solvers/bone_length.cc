#include "streaming/solvers/bone_length.h"

#include <cmath>
#include <cstdio>

namespace mend::streaming::solvers {

Status BoneLengthOptions::Validate() const {
  if (rounds < 1) return Status::InvalidArgument("bones rounds must be >= 1");
  if (sweeps < 1) return Status::InvalidArgument("bones sweeps must be >= 1");
  if (!(step > 0) || step > 1) return Status::InvalidArgument("bones step must be in (0, 1]");
  return skeleton.Validate();
}

namespace {

// Mean |length - d| over (frame, bone) pairs with a missing end.
double Violation(const std::vector<Bone>& bones, const Mask& observed, const Eigen::MatrixXd& x, bool inequality) {
  double sum = 0;
  long n = 0;
  for (Eigen::Index f = 0; f < x.rows(); ++f) {
    for (const Bone& b : bones) {
      if (b.length_mm <= 0 || (observed(f, b.a) && observed(f, b.b))) continue;
      const double len = (x.block(f, 3 * b.a, 1, 3) - x.block(f, 3 * b.b, 1, 3)).norm();
      const double v = len - b.length_mm;
      sum += inequality ? std::max(v, 0.0) : std::abs(v);
      ++n;
    }
  }
  return n ? sum / static_cast<double>(n) : 0.0;
}

}  // namespace

double ProjectBoneLengths(const std::vector<Bone>& bones, const Mask& observed, const BoneLengthOptions& o,
                          Eigen::MatrixXd* x) {
  for (Eigen::Index f = 0; f < x->rows(); ++f) {
    for (int sweep = 0; sweep < o.sweeps; ++sweep) {
      for (const Bone& b : bones) {
        const bool free_a = !observed(f, b.a), free_b = !observed(f, b.b);
        if (b.length_mm <= 0 || (!free_a && !free_b)) continue;
        const Eigen::RowVector3d v = x->block(f, 3 * b.a, 1, 3) - x->block(f, 3 * b.b, 1, 3);
        const double len = v.norm();
        if (len < 1e-9) continue;
        if (o.inequality && len <= b.length_mm) continue;
        const Eigen::RowVector3d correction = (o.step * (len - b.length_mm) / len) * v;
        if (free_a && free_b) {
          x->block(f, 3 * b.a, 1, 3) -= 0.5 * correction;
          x->block(f, 3 * b.b, 1, 3) += 0.5 * correction;
        } else if (free_a) {
          x->block(f, 3 * b.a, 1, 3) -= correction;
        } else {
          x->block(f, 3 * b.b, 1, 3) += correction;
        }
      }
    }
  }
  return Violation(bones, observed, *x, o.inequality);
}

Status BoneLengthSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  std::vector<Bone> bones;
  if (!problem.skeleton.empty()) {
    bones = ResolveBoneLengths(std::vector<Bone>(problem.skeleton.begin(), problem.skeleton.end()),
                               problem.positions_mm, problem.observed);
  } else {
    bones = ToBones(EstimateSkeleton(problem.positions_mm, problem.observed, options_.skeleton));
  }
  WarmStart warm;
  if (problem.warm_start != nullptr) warm = *problem.warm_start;
  WindowProblem inner = problem;
  Eigen::MatrixXd projected;
  double before = 0, after = 0;
  int iterations = 0;
  for (int round = 0; round < options_.rounds; ++round) {
    if (round > 0) {
      warm.completed_mm = projected;
      inner.warm_start = &warm;
    }
    Result<WindowSolution> solved = inner_->Solve(inner);
    if (!solved.ok()) return solved.status();
    iterations += solved->summary.iterations;
    out->summary = solved->summary;
    projected = std::move(solved->completed_mm);
    before = Violation(bones, problem.observed, projected, options_.inequality);
    after = ProjectBoneLengths(bones, problem.observed, options_, &projected);
    if (bones.empty()) break;
  }
  out->completed_mm = std::move(projected);
  out->summary.iterations = iterations;
  char note[128];
  std::snprintf(note, sizeof note, "bones: %zu, violation %.2f -> %.2f mm", bones.size(), before, after);
  out->summary.notes += (out->summary.notes.empty() ? "" : "; ") + std::string(note);
  return Status::Ok();
}

}  // namespace mend::streaming::solvers
