#include "streaming/solvers/schatten_p.h"

#include <algorithm>
#include <cmath>

#include "streaming/solvers/soft_impute.h"
#include "streaming/solvers/spectral.h"

namespace mend::streaming::solvers {

Status SchattenPOptions::Validate() const {
  if (!(p > 0) || p > 1) return Status::InvalidArgument("p must be in (0, 1]");
  if (!(weight_epsilon > 0)) return Status::InvalidArgument("weight_epsilon must be > 0");
  if (gst_iterations < 1) return Status::InvalidArgument("gst_iterations must be >= 1");
  return path.Validate();
}

Status SchattenPSolver::SolveImpl(const WindowProblem& problem, WindowSolution* out) const {
  const double p = options_.p;
  const double c_p = SchattenThresholdConstant(p);
  const bool weighted = options_.weighted;
  const double eps = options_.weight_epsilon;
  const int gst_iterations = options_.gst_iterations;
  const ShrinkFactory gst = [=](double lambda, const Eigen::VectorXd& previous) -> SpectralMap {
    const double penalty = p >= 1.0 ? lambda : std::pow(lambda / c_p, 2.0 - p);
    const double top = previous.size() ? previous(0) : 0.0;
    return [=](double s, int i) {
      double w = 1.0;
      if (weighted && top > 0 && i < previous.size()) w = top / (previous(i) + eps * top);
      // The GST threshold scales as (w l)^(1/(2-p)); GeneralizedSoftThreshold takes the weight in the penalty.
      return GeneralizedSoftThreshold(s, w * penalty, p, gst_iterations);
    };
  };
  const bool warm = problem.warm_start != nullptr && problem.warm_start->completed_mm.size() != 0;
  ProximalPathResult r =
      RunProximalPath(problem.positions_mm, problem.observed, InitialFill(problem), warm, options_.path, gst);
  out->completed_mm = std::move(r.completed);
  FillSummaryFromPath(r, &out->summary);
  out->summary.notes = "p " + std::to_string(p) + (weighted ? ", weighted" : "") + ", final lambda " +
                       std::to_string(r.final_lambda);
  return Status::Ok();
}

namespace {

Result<std::unique_ptr<WindowSolver>> Make(const SolverParams& params, bool weighted) {
  SchattenPOptions o;
  o.weighted = weighted;
  const char* name = weighted ? "weighted_schatten_p" : "schatten_p";
  ParamReader reader(name, params);
  reader.Read("p", &o.p);
  reader.Read("weight_epsilon", &o.weight_epsilon);
  reader.Read("gst_iterations", &o.gst_iterations);
  ReadPathParams(&reader, &o.path);
  if (Status s = reader.Finish(); !s.ok()) return s;
  if (Status s = o.Validate(); !s.ok()) return Status::InvalidArgument(std::string(name) + ": " + s.message());
  return std::unique_ptr<WindowSolver>(new SchattenPSolver(o));
}

}  // namespace

Result<std::unique_ptr<WindowSolver>> MakeSchattenPSolver(const SolverParams& params) { return Make(params, false); }
Result<std::unique_ptr<WindowSolver>> MakeWeightedSchattenPSolver(const SolverParams& params) {
  return Make(params, true);
}

}  // namespace mend::streaming::solvers
