// The WindowSolver contract, checked for every registered solver, plus the
// base-class safety net and the registry.
#include "streaming/solvers/window_solver.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "streaming/solvers/registry.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming::solvers {
namespace {

using testing::CutGaps;
using testing::Hide;
using testing::LowRankWindow;

class EverySolver : public ::testing::TestWithParam<std::string> {};

TEST_P(EverySolver, KeepsObservedEntriesBitForBitAndReturnsNoNaN) {
  const Eigen::MatrixXd truth = LowRankWindow(150, 10, 3, 7);
  const Mask mask = CutGaps(150, 10, 6, 30, 8);
  Eigen::MatrixXd x = Hide(truth, mask);
  // Garbage under the mask must never be read.
  for (int f = 0; f < x.rows(); ++f)
    for (int k = 0; k < 10; ++k)
      if (!mask(f, k)) x.block(f, 3 * k, 1, 3).setConstant(1e30);
  auto solver = MakeSolver(GetParam());
  ASSERT_TRUE(solver.ok()) << solver.status().ToString();
  WindowProblem problem(x, mask);
  auto solved = (*solver)->Solve(problem);
  ASSERT_TRUE(solved.ok()) << solved.status().ToString();
  const Eigen::MatrixXd& out = solved->completed_mm;
  ASSERT_EQ(out.rows(), x.rows());
  ASSERT_EQ(out.cols(), x.cols());
  EXPECT_TRUE(out.allFinite());
  EXPECT_LT(out.cwiseAbs().maxCoeff(), 1e6) << "garbage under the mask leaked into the fill";
  for (int f = 0; f < x.rows(); ++f) {
    for (int k = 0; k < 10; ++k) {
      if (!mask(f, k)) continue;
      for (int c = 0; c < 3; ++c) ASSERT_EQ(out(f, 3 * k + c), x(f, 3 * k + c)) << GetParam();
    }
  }
  EXPECT_NE(solved->summary.termination, Termination::kNotRun);
  EXPECT_FALSE(solved->summary.solver.empty());
  EXPECT_EQ(solved->summary.overridden.size(), 0) << "only the robust solver, when asked, overrides";
}

TEST_P(EverySolver, NothingMissingReturnsInputAndSaysSo) {
  const Eigen::MatrixXd x = LowRankWindow(60, 6, 2, 3);
  const Mask mask = Mask::Constant(60, 6, true);
  auto solver = MakeSolver(GetParam());
  ASSERT_TRUE(solver.ok());
  auto solved = (*solver)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(solved.ok());
  EXPECT_EQ(solved->summary.termination, Termination::kNothingMissing);
  EXPECT_TRUE(solved->summary.converged);
  EXPECT_TRUE((solved->completed_mm.array() == x.array()).all());
}

TEST_P(EverySolver, NoDataReturnsZerosAndKNoData) {
  const Eigen::MatrixXd x = Eigen::MatrixXd::Zero(40, 12);
  const Mask mask = Mask::Constant(40, 4, false);
  auto solver = MakeSolver(GetParam());
  ASSERT_TRUE(solver.ok());
  auto solved = (*solver)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(solved.ok());
  EXPECT_EQ(solved->summary.termination, Termination::kNoData);
  EXPECT_FALSE(solved->summary.converged);
  EXPECT_TRUE(solved->completed_mm.isZero());
}

TEST_P(EverySolver, MarkerNeverSeenInWindowStillFinite) {
  const Eigen::MatrixXd truth = LowRankWindow(80, 8, 2, 11);
  Mask mask = Mask::Constant(80, 8, true);
  mask.col(3).setConstant(false);
  for (int f = 10; f < 40; ++f) mask(f, 5) = false;
  auto solver = MakeSolver(GetParam());
  ASSERT_TRUE(solver.ok());
  const Eigen::MatrixXd x = Hide(truth, mask);
  auto solved = (*solver)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(solved.ok());
  EXPECT_TRUE(solved->completed_mm.allFinite());
}

TEST_P(EverySolver, RejectsMismatchedShapes) {
  auto solver = MakeSolver(GetParam());
  ASSERT_TRUE(solver.ok());
  const Eigen::MatrixXd x = Eigen::MatrixXd::Zero(10, 12);
  const Mask wrong_frames = Mask::Constant(9, 4, true);
  const Mask wrong_markers = Mask::Constant(10, 5, true);
  EXPECT_EQ((*solver)->Solve(WindowProblem(x, wrong_frames)).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ((*solver)->Solve(WindowProblem(x, wrong_markers)).status().code(), StatusCode::kInvalidArgument);
  Eigen::MatrixXd nan_x = x;
  nan_x(2, 4) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ((*solver)->Solve(WindowProblem(nan_x, Mask::Constant(10, 4, true))).status().code(),
            StatusCode::kInvalidArgument);
}

TEST_P(EverySolver, RejectsUnknownParameter) {
  auto solver = MakeSolver(GetParam(), {{"no_such_parameter", "1"}});
  EXPECT_FALSE(solver.ok());
  EXPECT_NE(solver.status().message().find("no_such_parameter"), std::string::npos);
}

std::vector<std::string> AllSolverNames() {
  std::vector<std::string> names;
  for (const SolverInfo& info : ListSolvers()) names.push_back(info.name);
  return names;
}

INSTANTIATE_TEST_SUITE_P(Registry, EverySolver, ::testing::ValuesIn(AllSolverNames()),
                         [](const ::testing::TestParamInfo<std::string>& info) { return info.param; });

// A solver that breaks its contract: the base class must catch it.
class NaNSolver final : public WindowSolver {
 public:
  explicit NaNSolver(bool diverge) : diverge_(diverge) {}
  std::string name() const override { return "nan"; }

 protected:
  Status SolveImpl(const WindowProblem& p, WindowSolution* out) const override {
    out->completed_mm = Eigen::MatrixXd::Constant(p.positions_mm.rows(), p.positions_mm.cols(),
                                                  diverge_ ? 1.0 : std::numeric_limits<double>::quiet_NaN());
    out->summary.termination = diverge_ ? Termination::kDiverged : Termination::kConverged;
    return Status::Ok();
  }

 private:
  bool diverge_;
};

TEST(WindowSolver, NonFiniteOutputBecomesInterpolationFallback) {
  const Eigen::MatrixXd truth = LowRankWindow(50, 4, 2, 5);
  Mask mask = Mask::Constant(50, 4, true);
  for (int f = 20; f < 30; ++f) mask(f, 1) = false;
  const Eigen::MatrixXd x = Hide(truth, mask);
  auto solved = NaNSolver(false).Solve(WindowProblem(x, mask));
  ASSERT_TRUE(solved.ok());
  EXPECT_TRUE(solved->completed_mm.allFinite());
  EXPECT_TRUE(solved->summary.fallback_used);
  EXPECT_FALSE(solved->summary.converged);
  EXPECT_EQ(solved->summary.termination, Termination::kNumericalFailure);
  EXPECT_TRUE(solved->completed_mm.isApprox(InterpolateGaps(x, mask)));
}

TEST(WindowSolver, DivergedSolverReturnsFallbackAndSaysSo) {
  const Eigen::MatrixXd truth = LowRankWindow(50, 4, 2, 5);
  Mask mask = Mask::Constant(50, 4, true);
  for (int f = 20; f < 30; ++f) mask(f, 2) = false;
  const Eigen::MatrixXd x = Hide(truth, mask);
  auto solved = NaNSolver(true).Solve(WindowProblem(x, mask));
  ASSERT_TRUE(solved.ok());
  EXPECT_EQ(solved->summary.termination, Termination::kDiverged);
  EXPECT_TRUE(solved->summary.fallback_used);
  EXPECT_TRUE(solved->completed_mm.isApprox(InterpolateGaps(x, mask)));
}

TEST(InterpolateGaps, LinearInsideHeldAtEdgesCentroidWhenNeverSeen) {
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(5, 6);
  Mask mask = Mask::Constant(5, 2, false);
  mask(1, 0) = true;
  x.block(1, 0, 1, 3) << 0, 0, 0;
  mask(3, 0) = true;
  x.block(3, 0, 1, 3) << 2, 4, 6;
  const Eigen::MatrixXd out = InterpolateGaps(x, mask);
  EXPECT_EQ(out.block(0, 0, 1, 3), Eigen::RowVector3d(0, 0, 0));
  EXPECT_EQ(out.block(2, 0, 1, 3), Eigen::RowVector3d(1, 2, 3));
  EXPECT_EQ(out.block(4, 0, 1, 3), Eigen::RowVector3d(2, 4, 6));
  // Marker 1 never seen: the centroid of the visible markers of the frame.
  EXPECT_EQ(out.block(3, 3, 1, 3), Eigen::RowVector3d(2, 4, 6));
  EXPECT_TRUE(out.allFinite());
}

TEST(SolverRegistry, UnknownNameListsKnownOnes) {
  auto solver = MakeSolver("no_such_method");
  ASSERT_FALSE(solver.ok());
  EXPECT_EQ(solver.status().code(), StatusCode::kNotFound);
  EXPECT_NE(solver.status().message().find("soft_impute"), std::string::npos);
}

TEST(SolverRegistry, RigidWrapsAndCanBeTurnedOff) {
  auto on = MakeSolver("soft_impute");
  ASSERT_TRUE(on.ok());
  EXPECT_EQ((*on)->name(), "rigid+soft_impute");
  auto off = MakeSolver("soft_impute", {{"rigid", "0"}});
  ASSERT_TRUE(off.ok());
  EXPECT_EQ((*off)->name(), "soft_impute");
  EXPECT_FALSE(MakeSolver("soft_impute", {{"rigid", "maybe"}}).ok());
}

TEST(SolverRegistry, ParsesKeyValue) {
  SolverParams p;
  ASSERT_TRUE(ParseSolverParam("lambda_min_ratio=0.01", &p).ok());
  ASSERT_TRUE(ParseSolverParam("rigid", &p).ok());
  EXPECT_EQ(p["lambda_min_ratio"], "0.01");
  EXPECT_EQ(p["rigid"], "1");
  EXPECT_FALSE(ParseSolverParam("=3", &p).ok());
  EXPECT_FALSE(MakeSolver("soft_impute", {{"max_iterations", "ten"}}).ok());
  EXPECT_FALSE(MakeSolver("soft_impute", {{"max_iterations", "0"}}).ok());
}

}  // namespace
}  // namespace mend::streaming::solvers
