#include "streaming/solvers/cp_completion.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

namespace mend::streaming::solvers {
namespace {

// offset + sum_r a_r o b_r o c_r as an F x 3M window; temporal factors are
// smooth (sinusoids) so the same tensor serves smooth_cp.
Eigen::MatrixXd CpTensor(int frames, int markers, int rank, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixXd a(frames, rank), b(markers, rank), c(3, rank);
  for (int r = 0; r < rank; ++r) {
    const double freq = 0.5 + 2.0 * (r + u(rng) * 0.3), phase = 3 * u(rng), amp = 100 * (1 + 0.3 * u(rng));
    for (int f = 0; f < frames; ++f) a(f, r) = amp * std::sin(freq * f / 30.0 + phase);
    for (int m = 0; m < markers; ++m) b(m, r) = u(rng);
    for (int d = 0; d < 3; ++d) c(d, r) = u(rng);
  }
  Eigen::MatrixXd x(frames, 3 * markers);
  for (int f = 0; f < frames; ++f) {
    for (int m = 0; m < markers; ++m) {
      for (int d = 0; d < 3; ++d) x(f, 3 * m + d) = (a.row(f).cwiseProduct(b.row(m)).cwiseProduct(c.row(d))).sum();
    }
  }
  Eigen::RowVectorXd offset(3 * markers);
  for (int j = 0; j < 3 * markers; ++j) offset(j) = 500 * u(rng);
  return x.rowwise() + offset;
}

// Scattered marker-frames plus one long gap; never a whole frame.
Mask RandomGaps(int frames, int markers, double share, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Mask observed = Mask::Constant(frames, markers, true);
  for (int f = 0; f < frames; ++f) {
    for (int m = 0; m < markers; ++m) {
      if (static_cast<double>(rng() >> 11) * 0x1.0p-53 < share) observed(f, m) = false;
    }
    observed(f, f % markers) = true;
  }
  for (int f = frames / 3; f < frames / 3 + 20; ++f) observed(f, 1) = false;
  return observed;
}

double RelativeGapError(const Eigen::MatrixXd& filled, const Eigen::MatrixXd& truth, const Mask& observed) {
  const Eigen::MatrixXd w = CoordinateWeights(observed);
  const Eigen::MatrixXd miss = (1.0 - w.array()).matrix();
  const Eigen::MatrixXd centred = truth.rowwise() - truth.colwise().mean();
  return (filled - truth).cwiseProduct(miss).norm() / centred.cwiseProduct(miss).norm();
}

TEST(CpCompletion, RecoversSeededLowRankTensorExactly) {
  const Eigen::MatrixXd truth = CpTensor(120, 10, 3, 21);
  const Mask observed = RandomGaps(120, 10, 0.2, 22);
  CpOptions options;
  options.rank = 3;
  options.max_iterations = 3000;
  options.ridge = 1e-12;
  options.tolerance = 1e-12;
  CpCompletionSolver solver("cp", options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->completed_mm.allFinite());
  EXPECT_EQ(r->summary.rank, 3);
  EXPECT_LT(RelativeGapError(r->completed_mm, truth, observed), 1e-5) << r->summary.iterations << " sweeps, "
                                                                     << TerminationName(r->summary.termination);
}

TEST(CpCompletion, SmoothVariantRecoversSmoothTensorClosely) {
  const Eigen::MatrixXd truth = CpTensor(120, 10, 3, 31);
  const Mask observed = RandomGaps(120, 10, 0.2, 32);
  CpOptions options;
  options.rank = 3;
  options.smoothness = 0.1;
  options.max_iterations = 3000;
  options.ridge = 1e-12;
  options.tolerance = 1e-10;
  CpCompletionSolver solver("smooth_cp", options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->completed_mm.allFinite());
  // The penalty biases the answer a little (alpha ||D a||^2 is not zero on a
  // sinusoid), so the tolerance is looser than for plain CP.
  EXPECT_LT(RelativeGapError(r->completed_mm, truth, observed), 5e-3);
  EXPECT_GT(r->summary.objective, 0.0);
}

TEST(CpCompletion, IterationCapIsReportedAsNotConverged) {
  const Eigen::MatrixXd truth = CpTensor(80, 8, 3, 51);
  const Mask observed = RandomGaps(80, 8, 0.2, 52);
  CpOptions options;
  options.rank = 3;
  options.max_iterations = 2;
  CpCompletionSolver solver("cp", options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->summary.termination, Termination::kMaxIterations);
  EXPECT_FALSE(r->summary.converged);
  EXPECT_EQ(r->summary.iterations, 2);
  EXPECT_GT(r->summary.final_residual, options.tolerance);
  EXPECT_TRUE(r->completed_mm.allFinite());
}

TEST(CpCompletion, NeverNanOnHostileWindows) {
  // A marker never seen, frames with one marker, a constant marker, and an
  // automatic rank larger than the data supports.
  const Eigen::MatrixXd truth = CpTensor(60, 6, 2, 61);
  Mask observed = RandomGaps(60, 6, 0.5, 62);
  observed.col(4).setConstant(false);
  for (int f = 10; f < 20; ++f) {
    observed.row(f).setConstant(false);
    observed(f, 0) = true;
  }
  Eigen::MatrixXd x = truth;
  x.col(6).setConstant(3.0);
  x.col(7).setConstant(3.0);
  x.col(8).setConstant(3.0);
  for (const char* name : {"cp", "smooth_cp"}) {
    Result<std::unique_ptr<WindowSolver>> solver =
        std::string(name) == "cp" ? MakeCpSolver({{"max_iterations", "50"}}) : MakeSmoothCpSolver({{"max_iterations", "50"}});
    ASSERT_TRUE(solver.ok());
    Result<WindowSolution> r = (*solver)->Solve(WindowProblem(x, observed));
    ASSERT_TRUE(r.ok()) << name;
    EXPECT_TRUE(r->completed_mm.allFinite()) << name;
    EXPECT_FALSE(r->summary.fallback_used) << name << ": " << r->summary.notes;
  }
}

TEST(CpCompletion, FactoriesValidateParameters) {
  EXPECT_TRUE(MakeCpSolver({{"rank", "12"}}).ok());
  EXPECT_FALSE(MakeCpSolver({{"alpha", "1"}}).ok());  // only smooth_cp has alpha
  EXPECT_TRUE(MakeSmoothCpSolver({{"alpha", "5"}}).ok());
  Result<std::unique_ptr<WindowSolver>> bad = MakeSmoothCpSolver({{"alpha", "-1"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("smooth_cp: alpha"), std::string::npos) << bad.status().message();
}

}  // namespace
}  // namespace mend::streaming::solvers
