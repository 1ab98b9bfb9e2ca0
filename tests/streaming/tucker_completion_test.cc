#include "streaming/solvers/tucker_completion.h"

#include <cmath>
#include <random>

#include <Eigen/QR>
#include <gtest/gtest.h>

namespace mend::streaming::solvers {
namespace {

Eigen::MatrixXd Orthonormal(int rows, int cols, std::mt19937_64* rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixXd m(rows, cols);
  for (int j = 0; j < cols; ++j) {
    for (int i = 0; i < rows; ++i) m(i, j) = u(*rng);
  }
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(m);
  return qr.householderQ() * Eigen::MatrixXd::Identity(rows, cols);
}

// offset + G x1 A1 x2 A2 x3 A3 as an F x 3M window, ranks (r1, r2, r3).
Eigen::MatrixXd TuckerTensor(int frames, int markers, int r1, int r2, int r3, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::MatrixXd a1 = Orthonormal(frames, r1, &rng), a2 = Orthonormal(markers, r2, &rng),
                        a3 = Orthonormal(3, r3, &rng);
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(frames, 3 * markers);
  for (int i = 0; i < r1; ++i) {
    for (int j = 0; j < r2; ++j) {
      for (int k = 0; k < r3; ++k) {
        const double g = 3000 * u(rng) / (1 + i);
        for (int m = 0; m < markers; ++m) {
          for (int d = 0; d < 3; ++d) x.col(3 * m + d) += g * a2(m, j) * a3(d, k) * a1.col(i);
        }
      }
    }
  }
  Eigen::RowVectorXd offset(3 * markers);
  for (int j = 0; j < 3 * markers; ++j) offset(j) = 800 * u(rng);
  return x.rowwise() + offset;
}

Mask RandomGaps(int frames, int markers, double share, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Mask observed = Mask::Constant(frames, markers, true);
  for (int f = 0; f < frames; ++f) {
    for (int m = 0; m < markers; ++m) {
      if (static_cast<double>(rng() >> 11) * 0x1.0p-53 < share) observed(f, m) = false;
    }
    observed(f, f % markers) = true;
  }
  for (int f = frames / 2; f < frames / 2 + 15; ++f) observed(f, 2) = false;
  return observed;
}

double RelativeGapError(const Eigen::MatrixXd& filled, const Eigen::MatrixXd& truth, const Mask& observed) {
  const Eigen::MatrixXd miss = (1.0 - CoordinateWeights(observed).array()).matrix();
  const Eigen::MatrixXd centred = truth.rowwise() - truth.colwise().mean();
  return (filled - truth).cwiseProduct(miss).norm() / centred.cwiseProduct(miss).norm();
}

TEST(TuckerCompletion, RecoversSeededLowRankTensorExactly) {
  const Eigen::MatrixXd truth = TuckerTensor(150, 12, 5, 4, 3, 71);
  const Mask observed = RandomGaps(150, 12, 0.2, 72);
  TuckerOptions options;
  options.time_rank = 5;
  options.marker_rank = 4;
  options.max_iterations = 3000;
  options.ridge = 1e-12;
  options.tolerance = 1e-12;
  TuckerCompletionSolver solver("tucker", options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_TRUE(r->completed_mm.allFinite());
  EXPECT_EQ(r->summary.rank, 5);
  EXPECT_LT(RelativeGapError(r->completed_mm, truth, observed), 1e-6)
      << r->summary.iterations << " sweeps, " << TerminationName(r->summary.termination);
}

TEST(TuckerCompletion, ProximalSweepsReachTheSameAnswer) {
  const Eigen::MatrixXd truth = TuckerTensor(120, 10, 4, 3, 2, 81);
  const Mask observed = RandomGaps(120, 10, 0.2, 82);
  TuckerOptions options;
  options.time_rank = 4;
  options.marker_rank = 3;
  options.coordinate_rank = 2;
  options.proximal = 0.5;
  options.max_iterations = 4000;
  options.ridge = 1e-12;
  options.tolerance = 1e-12;
  TuckerCompletionSolver solver("tucker", options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  EXPECT_LT(RelativeGapError(r->completed_mm, truth, observed), 1e-5);
}

TEST(TuckerCompletion, TemporalNuclearNormVariantStaysClose) {
  const Eigen::MatrixXd truth = TuckerTensor(120, 10, 4, 4, 3, 91);
  const Mask observed = RandomGaps(120, 10, 0.2, 92);
  TuckerOptions options;
  options.time_rank = 4;
  options.marker_rank = 4;
  options.nuclear_weight = 1e-3;
  options.max_iterations = 2000;
  options.ridge = 1e-12;
  TuckerCompletionSolver solver("tucker_tnn", options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->completed_mm.allFinite());
  // The nuclear term shrinks the fill a little toward lower energy.
  EXPECT_LT(RelativeGapError(r->completed_mm, truth, observed), 2e-2);
  EXPECT_GT(r->summary.objective, 0.0);
}

TEST(TuckerCompletion, IterationCapIsReportedAsNotConverged) {
  const Eigen::MatrixXd truth = TuckerTensor(80, 8, 4, 3, 3, 101);
  const Mask observed = RandomGaps(80, 8, 0.25, 102);
  for (const char* name : {"tucker", "tucker_tnn"}) {
    Result<std::unique_ptr<WindowSolver>> solver = std::string(name) == "tucker"
                                                       ? MakeTuckerSolver({{"max_iterations", "2"}})
                                                       : MakeTuckerTnnSolver({{"max_iterations", "2"}});
    ASSERT_TRUE(solver.ok());
    Result<WindowSolution> r = (*solver)->Solve(WindowProblem(truth, observed));
    ASSERT_TRUE(r.ok());
    EXPECT_EQ(r->summary.termination, Termination::kMaxIterations) << name;
    EXPECT_FALSE(r->summary.converged) << name;
    EXPECT_TRUE(r->completed_mm.allFinite()) << name;
  }
}

TEST(TuckerCompletion, NeverNanOnHostileWindows) {
  const Eigen::MatrixXd truth = TuckerTensor(50, 6, 3, 3, 3, 111);
  Mask observed = RandomGaps(50, 6, 0.5, 112);
  observed.col(3).setConstant(false);
  for (int f = 5; f < 15; ++f) {
    observed.row(f).setConstant(false);
    observed(f, 1) = true;
  }
  Eigen::MatrixXd x = truth;
  x.middleCols(0, 3).setConstant(-7.0);
  for (const char* name : {"tucker", "tucker_tnn"}) {
    Result<std::unique_ptr<WindowSolver>> solver = std::string(name) == "tucker"
                                                       ? MakeTuckerSolver({{"r1", "40"}, {"r2", "6"}})
                                                       : MakeTuckerTnnSolver({{"lambda", "0.5"}});
    ASSERT_TRUE(solver.ok());
    Result<WindowSolution> r = (*solver)->Solve(WindowProblem(x, observed));
    ASSERT_TRUE(r.ok()) << name;
    EXPECT_TRUE(r->completed_mm.allFinite()) << name;
    EXPECT_FALSE(r->summary.fallback_used) << name << ": " << r->summary.notes;
  }
}

TEST(TuckerCompletion, FactoriesValidateParameters) {
  EXPECT_TRUE(MakeTuckerSolver({{"r1", "10"}, {"r3", "2"}, {"rho", "0.1"}}).ok());
  EXPECT_FALSE(MakeTuckerSolver({{"lambda", "0.1"}}).ok());  // only tucker_tnn
  Result<std::unique_ptr<WindowSolver>> bad = MakeTuckerTnnSolver({{"r3", "4"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("tucker_tnn: r3"), std::string::npos) << bad.status().message();
}

}  // namespace
}  // namespace mend::streaming::solvers
