#include "streaming/solvers/local_low_rank.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "streaming/skeleton.h"
#include "streaming/solvers/soft_impute.h"

namespace mend::streaming::solvers {

Status LocalLowRankOptions::Validate() const {
  if (max_groups < 1) return Status::InvalidArgument("max_groups must be >= 1");
  if (!(rigidity_scale_mm > 0)) return Status::InvalidArgument("rigidity_scale_mm must be > 0");
  if (!(align_scale_mm > 0)) return Status::InvalidArgument("align_scale_mm must be > 0");
  if (!(min_weight >= 0) || min_weight >= 1) return Status::InvalidArgument("min_weight must be in [0, 1)");
  if (min_markers < 3) return Status::InvalidArgument("min_markers must be >= 3");
  if (!(p > 0) || p > 1) return Status::InvalidArgument("p must be in (0, 1]");
  if (Status s = rigid.Validate(); !s.ok()) return s;
  return path.Validate();
}

namespace {

// Distance std as a rigidity metric, finite everywhere (never co-observed or
// once co-observed pairs count as far apart).
Eigen::MatrixXd RigidityMatrix(const PairDistances& d) {
  Eigen::MatrixXd s = d.std_mm;
  double worst = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    if (std::isfinite(s(i))) worst = std::max(worst, s(i));
  }
  const double missing = std::max(1.0, 10.0 * worst);
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    if (!std::isfinite(s(i))) s(i) = missing;
  }
  s.diagonal().setZero();
  return s;
}

std::vector<std::vector<int>> GroupTargets(const std::vector<int>& targets, const Eigen::MatrixXd& rigidity,
                                           int max_groups) {
  std::vector<std::vector<int>> groups;
  if (static_cast<int>(targets.size()) <= max_groups) {
    for (int t : targets) groups.push_back({t});
    return groups;
  }
  // Farthest-point seeds.
  std::vector<int> seeds = {targets.front()};
  while (static_cast<int>(seeds.size()) < max_groups) {
    int best = -1;
    double best_d = -1;
    for (int t : targets) {
      double d = std::numeric_limits<double>::infinity();
      for (int s : seeds) d = std::min(d, rigidity(t, s));
      if (d > best_d) {
        best_d = d;
        best = t;
      }
    }
    if (best_d <= 0) break;
    seeds.push_back(best);
  }
  groups.assign(seeds.size(), {});
  for (int t : targets) {
    size_t k = 0;
    for (size_t i = 1; i < seeds.size(); ++i) {
      if (rigidity(t, seeds[i]) < rigidity(t, seeds[k])) k = i;
    }
    groups[k].push_back(t);
  }
  return groups;
}

}  // namespace

Status LocalLowRankSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const Eigen::MatrixXd& x = problem.positions_mm;
  const Mask& observed = problem.observed;
  const int frames = problem.frame_count();
  const int markers = problem.marker_count();
  const Eigen::MatrixXd initial = InitialFill(problem);
  const bool warm = problem.warm_start != nullptr && problem.warm_start->completed_mm.size() != 0;
  out->completed_mm = initial;

  std::vector<int> targets;
  for (int m = 0; m < markers; ++m) {
    if (observed.col(m).count() < frames) targets.push_back(m);
  }
  const PairDistances distances = ComputePairDistances(x, observed);
  const Eigen::MatrixXd rigidity = RigidityMatrix(distances);
  const std::vector<std::vector<int>> groups = GroupTargets(targets, rigidity, options_.max_groups);

  bool all_converged = true;
  bool any_diverged = false;
  std::string widths;
  for (const std::vector<int>& group : groups) {
    // Weights of every marker for this group: a broad one for the low-rank
    // fit, a sharp one (markers on the targets' own segment) for the frame.
    Eigen::VectorXd weight(markers), align_weight(markers);
    for (int j = 0; j < markers; ++j) {
      double s = std::numeric_limits<double>::infinity();
      for (int t : group) s = std::min(s, rigidity(j, t));
      const double r = s / options_.rigidity_scale_mm;
      weight(j) = 1.0 / (1.0 + r * r);
      const double a = s / options_.align_scale_mm;
      align_weight(j) = 1.0 / (1.0 + a * a * a * a);
    }
    for (int t : group) weight(t) = align_weight(t) = 1.0;
    if (!options_.align_on_partners) {
      align_weight = weight;
    } else {
      // Weighted least squares has no breakdown point: a marker across a
      // joint with a small weight still drags the fit by its large residual.
      // So the frame is fitted on the rigid partners only (a_j >= 0.1), and
      // on at least the 3 most rigid non-targets. Partners are rigid, so it
      // does not matter which of them a frame shows: gaps in them are fine.
      std::vector<int> by_rigidity;
      for (int j = 0; j < markers; ++j) {
        if (std::find(group.begin(), group.end(), j) == group.end()) by_rigidity.push_back(j);
      }
      std::stable_sort(by_rigidity.begin(), by_rigidity.end(),
                       [&](int a, int b) { return align_weight(a) > align_weight(b); });
      for (size_t i = 0; i < by_rigidity.size(); ++i) {
        const int j = by_rigidity[i];
        if (i >= 3 && align_weight(j) < 0.1) align_weight(j) = 0.0;
      }
    }
    std::vector<int> order(markers);
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return weight(a) > weight(b); });
    std::vector<int> selected;
    for (int j : order) {
      if (static_cast<int>(selected.size()) < options_.min_markers || weight(j) >= options_.min_weight) {
        selected.push_back(j);
      }
    }
    const int width = static_cast<int>(selected.size());
    widths += (widths.empty() ? "" : ",") + std::to_string(width);
    // Sub-window.
    Eigen::MatrixXd sub_x(frames, 3 * width), sub_init(frames, 3 * width);
    Mask sub_mask(frames, width);
    Eigen::VectorXd sub_weight(width), sub_align(width);
    for (int k = 0; k < width; ++k) {
      const int j = selected[k];
      sub_x.middleCols(3 * k, 3) = x.middleCols(3 * j, 3);
      sub_init.middleCols(3 * k, 3) = initial.middleCols(3 * j, 3);
      sub_mask.col(k) = observed.col(j);
      sub_weight(k) = weight(j);
      sub_align(k) = align_weight(j);
    }
    // Unobserved values are unspecified: zero them so nothing reads garbage.
    RestoreObserved(sub_x, sub_mask, &sub_init);
    std::vector<RigidTransform> transforms;
    if (options_.local_rigid) {
      RigidNormalizationOptions rigid = options_.rigid;
      if (options_.align_on_partners) rigid.gappy_weight = 1.0;  // the prior already picked rigid partners
      const RigidAlignment align = AlignWindow(sub_x, sub_mask, rigid, sub_align);
      transforms = align.frame_to_reference;
      sub_x = TransformWindow(sub_x, transforms, false);
      sub_init = TransformWindow(sub_init, transforms, false);
    }
    Eigen::RowVectorXd column_scale(3 * width);
    for (int k = 0; k < width; ++k) column_scale.segment(3 * k, 3).setConstant(sub_weight(k));
    sub_x = sub_x.array().rowwise() * column_scale.array();
    sub_init = sub_init.array().rowwise() * column_scale.array();
    const double p = options_.p;
    const double c_p = SchattenThresholdConstant(p);
    ProximalPathResult r = RunProximalPath(
        sub_x, sub_mask, sub_init, warm, options_.path, [p, c_p](double lambda, const Eigen::VectorXd&) -> SpectralMap {
          if (p >= 1.0) return [lambda](double s, int) { return std::max(s - lambda, 0.0); };
          const double penalty = std::pow(lambda / c_p, 2.0 - p);
          return [penalty, p](double s, int) { return GeneralizedSoftThreshold(s, penalty, p); };
        });
    out->summary.iterations += r.iterations;
    out->summary.rank = std::max(out->summary.rank, r.rank);
    all_converged = all_converged && r.converged;
    any_diverged = any_diverged || r.diverged;
    if (r.diverged) continue;  // keep the initial fill for this group
    Eigen::MatrixXd sub_out = r.completed.array().rowwise() / column_scale.array();
    if (options_.local_rigid) sub_out = TransformWindow(sub_out, transforms, true);
    for (int k = 0; k < width; ++k) {
      const int j = selected[k];
      if (std::find(group.begin(), group.end(), j) == group.end()) continue;
      for (int f = 0; f < frames; ++f) {
        if (!observed(f, j)) out->completed_mm.block(f, 3 * j, 1, 3) = sub_out.block(f, 3 * k, 1, 3);
      }
    }
  }
  out->summary.termination = all_converged ? Termination::kConverged : Termination::kMaxIterations;
  if (any_diverged) out->summary.notes = "a group diverged and kept the interpolated fill; ";
  out->summary.notes += std::to_string(groups.size()) + " groups, widths " + widths;
  return Status::Ok();
}

Result<std::unique_ptr<WindowSolver>> MakeLocalLowRankSolver(const SolverParams& params) {
  LocalLowRankOptions o;
  ParamReader reader("local_low_rank", params);
  reader.Read("max_groups", &o.max_groups);
  reader.Read("rigidity_scale_mm", &o.rigidity_scale_mm);
  reader.Read("align_scale_mm", &o.align_scale_mm);
  reader.Read("align_on_partners", &o.align_on_partners);
  reader.Read("min_weight", &o.min_weight);
  reader.Read("min_markers", &o.min_markers);
  reader.Read("local_rigid", &o.local_rigid);
  reader.Read("p", &o.p);
  ReadPathParams(&reader, &o.path);
  if (Status s = reader.Finish(); !s.ok()) return s;
  if (Status s = o.Validate(); !s.ok()) return Status::InvalidArgument("local_low_rank: " + s.message());
  return std::unique_ptr<WindowSolver>(new LocalLowRankSolver(o));
}

}  // namespace mend::streaming::solvers
