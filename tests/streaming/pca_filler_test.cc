#include "streaming/solvers/pca_filler.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "streaming/solvers/linear_interpolation.h"

namespace mend::streaming::solvers {
namespace {

// A synthetic body: M markers within ~300 mm whose centred positions are an
// exact rank-3 function of time (three sinusoids of unrelated frequency), plus
// a travelling translation. Seeded.
Eigen::MatrixXd LowRankMarkers(int frames, int markers, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixXd base(markers, 3), w(3 * markers, 3);
  for (int m = 0; m < markers; ++m) base.row(m) << 150 * u(rng), 150 * u(rng), 150 * u(rng);
  for (int i = 0; i < 3 * markers; ++i) w.row(i) << 40 * u(rng), 40 * u(rng), 40 * u(rng);
  Eigen::MatrixXd x(frames, 3 * markers);
  for (int f = 0; f < frames; ++f) {
    const double t = f / 120.0;
    Eigen::Vector3d s(std::sin(2.1 * t), std::cos(3.7 * t + 0.3), std::sin(5.3 * t + 1.0));
    const Eigen::Vector3d travel(500 + 300 * t, -200 + 50 * t, 900);
    for (int m = 0; m < markers; ++m) {
      x.block(f, 3 * m, 1, 3) = (base.row(m).transpose() + w.middleRows(3 * m, 3) * s + travel).transpose();
    }
  }
  return x;
}

double MeanErrorOnGaps(const Eigen::MatrixXd& filled, const Eigen::MatrixXd& truth, const Mask& observed) {
  double sum = 0;
  int n = 0;
  for (int f = 0; f < observed.rows(); ++f) {
    for (int m = 0; m < observed.cols(); ++m) {
      if (observed(f, m)) continue;
      sum += (filled.block(f, 3 * m, 1, 3) - truth.block(f, 3 * m, 1, 3)).norm();
      ++n;
    }
  }
  return n ? sum / n : 0.0;
}

TEST(PcaFiller, RecoversLowRankMarkerSetFarBetterThanInterpolation) {
  const int frames = 600, markers = 10;
  const Eigen::MatrixXd truth = LowRankMarkers(frames, markers, 7);
  Mask observed = Mask::Constant(frames, markers, true);
  for (int f = 100; f < 340; ++f) observed(f, 2) = false;  // 2 s gap
  for (int f = 300; f < 330; ++f) observed(f, 5) = false;  // overlaps marker 2's gap
  for (int f = 450; f < 600; ++f) observed(f, 7) = false;  // to the end
  PcaFillerSolver solver{PcaFillerOptions{}};
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(r->summary.termination, Termination::kConverged);
  EXPECT_EQ(r->summary.iterations, 3);  // three gap markers reconstructed
  EXPECT_FALSE(r->summary.fallback_used);
  EXPECT_TRUE(r->completed_mm.allFinite());
  const double pca = MeanErrorOnGaps(r->completed_mm, truth, observed);
  LinearInterpolationSolver linear;
  const double lin = MeanErrorOnGaps(linear.Solve(WindowProblem(truth, observed))->completed_mm, truth, observed);
  // The markers move by ~100 mm; the known answer is reached to well under 1 mm
  // (the small missing-marker weight leaves a bias of order weight^2).
  EXPECT_LT(pca, 0.5) << "linear " << lin;
  EXPECT_GT(lin, 20 * pca);
}

TEST(PcaFiller, StrategyR1AlsoRecoversTheKnownAnswer) {
  const int frames = 400, markers = 8;
  const Eigen::MatrixXd truth = LowRankMarkers(frames, markers, 11);
  Mask observed = Mask::Constant(frames, markers, true);
  for (int f = 50; f < 150; ++f) observed(f, 1) = false;
  for (int f = 120; f < 200; ++f) observed(f, 4) = false;
  PcaFillerOptions options;
  options.strategy = PcaFillerOptions::Strategy::kR1;
  PcaFillerSolver solver(options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  EXPECT_LT(MeanErrorOnGaps(r->completed_mm, truth, observed), 1.0);
}

TEST(PcaFiller, NoCompleteMarkerFallsBackAndSaysWhy) {
  const int frames = 100, markers = 5;
  const Eigen::MatrixXd truth = LowRankMarkers(frames, markers, 3);
  Mask observed = Mask::Constant(frames, markers, true);
  for (int m = 0; m < markers; ++m) observed(10 * m + 5, m) = false;  // every marker misses a frame
  PcaFillerSolver solver{PcaFillerOptions{}};
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->summary.fallback_used);
  EXPECT_FALSE(r->summary.converged);
  EXPECT_EQ(r->summary.termination, Termination::kNumericalFailure);
  EXPECT_NE(r->summary.notes.find("no complete marker"), std::string::npos) << r->summary.notes;
  EXPECT_TRUE(r->completed_mm.allFinite());
}

TEST(PcaFiller, NoCompleteFrameFallsBackAndSaysWhy) {
  // Strategy R1 trains on frames where every marker is seen: here there are none.
  const int frames = 100, markers = 6;
  const Eigen::MatrixXd truth = LowRankMarkers(frames, markers, 5);
  Mask observed = Mask::Constant(frames, markers, true);
  for (int f = 0; f < frames; ++f) observed(f, f % 2) = false;
  PcaFillerOptions options;
  options.strategy = PcaFillerOptions::Strategy::kR1;
  PcaFillerSolver solver(options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->summary.fallback_used);
  EXPECT_EQ(r->summary.termination, Termination::kNumericalFailure);
  EXPECT_NE(r->summary.notes.find("no complete frame"), std::string::npos) << r->summary.notes;
  EXPECT_TRUE(r->completed_mm.allFinite());
}

// Markers 0, 1, 2 are neighbours that take turns to vanish (frame f misses
// marker f % 3): any two are seen together, never all three, so under R2 no
// frame is complete for any of them.
Mask TakingTurns(int frames, int markers) {
  Mask observed = Mask::Constant(frames, markers, true);
  for (int f = 0; f < frames; ++f) observed(f, f % 3) = false;
  return observed;
}

TEST(PcaFiller, NoCompleteFrameForAnyMarkerUnderR2FallsBack) {
  const int frames = 120, markers = 6;
  const Eigen::MatrixXd truth = LowRankMarkers(frames, markers, 5);
  const Mask observed = TakingTurns(frames, markers);
  PcaFillerOptions options;
  options.distal_threshold = 100.0;  // keep every marker as a neighbour
  PcaFillerSolver solver(options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->summary.fallback_used);
  EXPECT_NE(r->summary.notes.find("no complete frame"), std::string::npos) << r->summary.notes;
  EXPECT_TRUE(r->completed_mm.allFinite());
}

TEST(PcaFiller, MarkerWithoutTrainingFramesIsInterpolatedAndNamed) {
  const int frames = 210, markers = 7;
  const Eigen::MatrixXd truth = LowRankMarkers(frames, markers, 9);
  Mask observed = TakingTurns(frames, markers);
  for (int f = 40; f < 80; ++f) observed(f, 4) = false;  // overlaps 0-2, which are dropped for it
  PcaFillerOptions options;
  options.distal_threshold = 100.0;
  PcaFillerSolver solver(options);
  Result<WindowSolution> r = solver.Solve(WindowProblem(truth, observed));
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->summary.fallback_used);
  EXPECT_EQ(r->summary.iterations, 1);
  EXPECT_NE(r->summary.notes.find("marker(s) 0, 1, 2"), std::string::npos) << r->summary.notes;
  EXPECT_TRUE(r->completed_mm.allFinite());
}

TEST(PcaFiller, FactoryValidatesParameters) {
  EXPECT_TRUE(MakePcaFillerSolver({{"strategy", "r1"}, {"sigma_mm", "150"}}).ok());
  Result<std::unique_ptr<WindowSolver>> bad = MakePcaFillerSolver({{"min_cum_sv", "1.5"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("min_cum"), std::string::npos);
  EXPECT_FALSE(MakePcaFillerSolver({{"strategy", "r3"}}).ok());
}

}  // namespace
}  // namespace mend::streaming::solvers
