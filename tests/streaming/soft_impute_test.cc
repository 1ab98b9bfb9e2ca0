#include "streaming/solvers/soft_impute.h"

#include <gtest/gtest.h>

#include "streaming/solvers/registry.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming::solvers {
namespace {

using namespace mend::streaming::testing;

Result<WindowSolution> RunSolver(const std::string& name, const SolverParams& params, const Eigen::MatrixXd& x,
                           const Mask& mask, const WarmStart* warm = nullptr) {
  auto solver = MakeSolver(name, params);
  EXPECT_TRUE(solver.ok()) << solver.status().ToString();
  WindowProblem p(x, mask);
  p.warm_start = warm;
  return (*solver)->Solve(p);
}

TEST(SoftImpute, RecoversExactLowRankFromRandomEntries) {
  const Eigen::MatrixXd truth = LowRankWindow(240, 20, 3, 1);
  const Mask mask = RandomMask(240, 20, 0.7, 2);
  auto r = RunSolver("soft_impute", {{"rigid", "0"}, {"lambda_min_ratio", "1e-6"}, {"tolerance", "1e-9"},
                               {"max_iterations", "3000"}}, Hide(truth, mask), mask);
  ASSERT_TRUE(r.ok());
  EXPECT_LT(MissingRelativeError(r->completed_mm, truth, mask), 1e-3);
  EXPECT_EQ(r->summary.rank, 3);
  EXPECT_TRUE(r->summary.converged);
}

TEST(SoftImpute, RecoversLowRankAcrossMarkerGaps) {
  const Eigen::MatrixXd truth = LowRankWindow(300, 15, 4, 3);
  const Mask mask = CutGaps(300, 15, 8, 60, 4);
  auto r = RunSolver("soft_impute", {{"rigid", "0"}, {"lambda_min_ratio", "1e-6"}, {"tolerance", "1e-9"},
                               {"max_iterations", "3000"}}, Hide(truth, mask), mask);
  ASSERT_TRUE(r.ok());
  EXPECT_LT(MissingRelativeError(r->completed_mm, truth, mask), 1e-3);
  // Far better than interpolating the gaps.
  const double interp = MissingRelativeError(InterpolateGaps(Hide(truth, mask), mask), truth, mask);
  EXPECT_LT(MissingRelativeError(r->completed_mm, truth, mask), 0.01 * interp);
}

TEST(SoftImpute, RigidNormalizationUndoesGlobalMotion) {
  // A low-rank body that turns and travels is not low rank in the world frame.
  const Eigen::MatrixXd body = LowRankWindow(300, 12, 2, 5) * 0.2;
  const Eigen::MatrixXd world = MoveRigidly(body, 6);
  const Mask mask = CutGaps(300, 12, 5, 60, 7);
  auto plain = RunSolver("soft_impute", {{"rigid", "0"}}, Hide(world, mask), mask);
  auto rigid = RunSolver("soft_impute", {{"rigid", "1"}}, Hide(world, mask), mask);
  ASSERT_TRUE(plain.ok() && rigid.ok());
  const double e_plain = MissingMeanError(plain->completed_mm, world, mask);
  const double e_rigid = MissingMeanError(rigid->completed_mm, world, mask);
  EXPECT_LT(e_rigid, 0.5 * e_plain) << "plain " << e_plain << " mm, rigid " << e_rigid << " mm";
  EXPECT_NE(rigid->summary.notes.find("rigid"), std::string::npos);
}

TEST(SoftImpute, WarmStartFromASolutionConvergesFaster) {
  const Eigen::MatrixXd truth = LowRankWindow(240, 12, 3, 8);
  const Mask mask = CutGaps(240, 12, 6, 40, 9);
  const Eigen::MatrixXd x = Hide(truth, mask);
  auto cold = RunSolver("soft_impute", {{"rigid", "0"}}, x, mask);
  ASSERT_TRUE(cold.ok());
  WarmStart warm;
  warm.completed_mm = cold->completed_mm;
  auto hot = RunSolver("soft_impute", {{"rigid", "0"}}, x, mask, &warm);
  ASSERT_TRUE(hot.ok());
  EXPECT_LT(hot->summary.iterations, cold->summary.iterations);
  EXPECT_LT(MissingRelativeError(hot->completed_mm, truth, mask),
            MissingRelativeError(cold->completed_mm, truth, mask) * 1.5 + 1e-6);
}

TEST(SoftImpute, IterationCapIsReportedAsNotConverged) {
  const Eigen::MatrixXd truth = LowRankWindow(200, 10, 3, 10);
  const Mask mask = CutGaps(200, 10, 5, 40, 11);
  auto r = RunSolver("soft_impute", {{"rigid", "0"}, {"max_iterations", "3"}, {"tolerance", "1e-12"}}, Hide(truth, mask),
               mask);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->summary.termination, Termination::kMaxIterations);
  EXPECT_FALSE(r->summary.converged);
  EXPECT_EQ(r->summary.iterations, 3);
  EXPECT_TRUE(r->completed_mm.allFinite());
}

TEST(Svt, RecoversLowRankAndReportsResidual) {
  const Eigen::MatrixXd truth = LowRankWindow(240, 20, 2, 12);
  const Mask mask = RandomMask(240, 20, 0.8, 13);
  auto r = RunSolver("svt", {{"rigid", "0"}, {"tolerance", "1e-4"}, {"max_iterations", "3000"}}, Hide(truth, mask), mask);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->summary.converged) << r->summary.notes;
  EXPECT_LT(r->summary.final_residual, 1e-4);
  EXPECT_LT(MissingRelativeError(r->completed_mm, truth, mask), 2e-2);
}

TEST(Svt, IterationCapIsReportedAsNotConverged) {
  const Eigen::MatrixXd truth = LowRankWindow(120, 8, 2, 14);
  const Mask mask = CutGaps(120, 8, 4, 30, 15);
  auto r = RunSolver("svt", {{"max_iterations", "2"}}, Hide(truth, mask), mask);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->summary.termination, Termination::kMaxIterations);
  EXPECT_FALSE(r->summary.converged);
  EXPECT_TRUE(r->completed_mm.allFinite());
}

}  // namespace
}  // namespace mend::streaming::solvers
