// The gap-bridge decorator (streaming/solvers/gap_bridge.h): the contract of
// every window solver, continuity at the gap ends, and better fills than the
// inner solver where the window is not exactly low rank.
#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "solver_test_util.h"
#include "streaming/solvers/gap_bridge.h"
#include "streaming/solvers/registry.h"

namespace mend::streaming::solvers {
namespace {

using streaming::testing::LowRankWindow;
using streaming::testing::MissingMeanError;

// A rank-4 window plus each marker's own smooth motion (not in any low-rank
// model of the other markers): what a skin marker does on a body.
Eigen::MatrixXd NotQuiteLowRank(int frames, int markers, uint64_t seed) {
  Eigen::MatrixXd x = LowRankWindow(frames, markers, 4, seed);
  std::mt19937_64 rng(seed + 1);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (int c = 0; c < x.cols(); ++c) {
    const double freq = 0.3 + uniform(rng), phase = 6.28 * uniform(rng), amp = 4.0 + 8.0 * uniform(rng);
    for (int f = 0; f < frames; ++f) x(f, c) += amp * std::sin(6.283 * freq * f / 120.0 + phase);
  }
  return x;
}

// Short gaps (1-10 frames) at random: the flicker protocol's shape.
Mask Flicker(int frames, int markers, uint64_t seed) {
  std::mt19937_64 rng(seed);
  Mask m = Mask::Constant(frames, markers, true);
  for (int g = 0; g < frames * markers / 60; ++g) {
    const int marker = int(rng() % uint64_t(markers));
    const int length = 1 + int(rng() % 10);
    const int start = int(rng() % uint64_t(frames - length));
    for (int f = start; f < start + length; ++f) m(f, marker) = false;
  }
  return m;
}

// Largest step between a gap's first/last filled value and its observed neighbour,
// relative to the typical frame-to-frame step of the truth there.
double MeanJump(const Eigen::MatrixXd& filled, const Mask& observed) {
  double sum = 0;
  int n = 0;
  for (int m = 0; m < observed.cols(); ++m)
    for (int f = 1; f < observed.rows(); ++f)
      if (observed(f - 1, m) != observed(f, m)) {
        sum += (filled.block<1, 3>(f, 3 * m) - filled.block<1, 3>(f - 1, 3 * m)).norm();
        ++n;
      }
  return n ? sum / n : 0.0;
}

TEST(GapBridge, KeepsObservedEntriesAndImprovesShortGapsOfAnInexactModel) {
  const Eigen::MatrixXd truth = NotQuiteLowRank(600, 20, 7);
  const Mask mask = Flicker(600, 20, 8);
  Eigen::MatrixXd x = truth;
  for (int f = 0; f < x.rows(); ++f)
    for (int m = 0; m < 20; ++m)
      if (!mask(f, m)) x.block<1, 3>(f, 3 * m).setConstant(-1e9);  // garbage under the mask

  auto plain = MakeSolver("soft_impute", {{"rigid", "0"}});
  auto bridged = MakeSolver("soft_impute", {{"rigid", "0"}, {"bridge", "1"}});
  ASSERT_TRUE(plain.ok() && bridged.ok());
  EXPECT_EQ((*bridged)->name(), "bridge+soft_impute");
  auto a = (*plain)->Solve(WindowProblem(x, mask));
  auto b = (*bridged)->Solve(WindowProblem(x, mask));
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_TRUE(b->completed_mm.allFinite());
  for (int f = 0; f < x.rows(); ++f)
    for (int m = 0; m < 20; ++m)
      if (mask(f, m)) {
        ASSERT_EQ((b->completed_mm.block<1, 3>(f, 3 * m)), (x.block<1, 3>(f, 3 * m)));
      }
  const double ea = MissingMeanError(a->completed_mm, truth, mask);
  const double eb = MissingMeanError(b->completed_mm, truth, mask);
  EXPECT_LT(eb, 0.7 * ea) << "bridged " << eb << " mm vs " << ea << " mm";
  EXPECT_LT(MeanJump(b->completed_mm, mask), MeanJump(a->completed_mm, mask));
  EXPECT_NE(b->summary.notes.find("bridge:"), std::string::npos) << b->summary.notes;
}

TEST(GapBridge, SplineFusionTakesTheBetterFillOfEachGap) {
  // Flicker on a smooth but not-quite-low-rank body: the spline pins a gap of
  // a few frames down better than the model does, so the fused fill must beat
  // the bridged model alone and come close to the spline; on long gaps of an
  // exactly low-rank window (ExactLowRankStaysExact) the model's own misses
  // are ~0 and it keeps the gap.
  const Eigen::MatrixXd truth = NotQuiteLowRank(600, 20, 11);
  const Mask mask = Flicker(600, 20, 12);
  auto unfused = MakeSolver("soft_impute", {{"rigid", "0"}, {"bridge", "1"}, {"bridge_fuse", "0"}});
  auto fused = MakeSolver("soft_impute", {{"rigid", "0"}, {"bridge", "1"}});
  auto spline = MakeSolver("spline", {});
  ASSERT_TRUE(unfused.ok() && fused.ok() && spline.ok());
  auto u = (*unfused)->Solve(WindowProblem(truth, mask));
  auto f = (*fused)->Solve(WindowProblem(truth, mask));
  auto s = (*spline)->Solve(WindowProblem(truth, mask));
  ASSERT_TRUE(u.ok() && f.ok() && s.ok());
  ASSERT_TRUE(f->completed_mm.allFinite());
  const double eu = MissingMeanError(u->completed_mm, truth, mask);
  const double ef = MissingMeanError(f->completed_mm, truth, mask);
  const double es = MissingMeanError(s->completed_mm, truth, mask);
  EXPECT_LT(ef, 0.8 * eu) << "fused " << ef << " mm, bridged " << eu << " mm, spline " << es << " mm";
  EXPECT_LT(ef, 1.25 * es) << "fused " << ef << " mm, spline " << es << " mm";
  EXPECT_NE(f->summary.notes.find("fused with a spline"), std::string::npos) << f->summary.notes;
  EXPECT_NE(u->summary.notes.find(", 0 fused with a spline"), std::string::npos) << u->summary.notes;
  std::printf("GAPBRIDGE fused %.3f mm, bridged %.3f mm, spline %.3f mm\n", ef, eu, es);
}

TEST(GapBridge, ExactLowRankStaysExact) {
  // The inner model is exact: its residuals at the gap ends are ~0, so the
  // correction changes nothing that matters.
  const Eigen::MatrixXd truth = LowRankWindow(400, 15, 3, 3);
  const Mask mask = streaming::testing::CutGaps(400, 15, 12, 30, 4);
  auto bridged = MakeSolver("soft_impute", {{"rigid", "0"}, {"bridge", "1"}, {"lambda_min_ratio", "1e-6"}});
  ASSERT_TRUE(bridged.ok());
  auto b = (*bridged)->Solve(WindowProblem(truth, mask));
  ASSERT_TRUE(b.ok());
  EXPECT_LT(streaming::testing::MissingRelativeError(b->completed_mm, truth, mask), 1e-2);
}

TEST(GapBridge, SparseMarkersAndEdgesNeverFailOrNan) {
  // A marker seen in one frame only, a gap touching each window edge, frames
  // with few markers: the budgets keep the inner problem valid.
  const Eigen::MatrixXd truth = NotQuiteLowRank(120, 6, 11);
  Mask mask = Mask::Constant(120, 6, true);
  for (int f = 0; f < 120; ++f) mask(f, 0) = f == 60;
  for (int f = 0; f < 20; ++f) mask(f, 1) = false;
  for (int f = 100; f < 120; ++f) mask(f, 2) = false;
  for (int f = 40; f < 50; ++f) mask.row(f).tail(4).setConstant(false);
  auto bridged = MakeSolver("soft_impute", {{"bridge", "1"}, {"bridge_frames", "5"}});
  ASSERT_TRUE(bridged.ok());
  auto b = (*bridged)->Solve(WindowProblem(truth, mask));
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_TRUE(b->completed_mm.allFinite());
  EXPECT_FALSE(b->summary.fallback_used) << b->summary.notes;
  EXPECT_EQ(b->completed_mm(60, 0), truth(60, 0));
}

TEST(GapBridge, ParametersAreValidated) {
  EXPECT_FALSE(MakeSolver("soft_impute", {{"bridge", "1"}, {"bridge_frames", "0"}}).ok());
  EXPECT_FALSE(MakeSolver("soft_impute", {{"bridge", "1"}, {"bridge_keep", "1.5"}}).ok());
  EXPECT_FALSE(MakeSolver("soft_impute", {{"bridge", "1"}, {"bridge_min_visible", "2"}}).ok());
  EXPECT_FALSE(MakeSolver("soft_impute", {{"bridge", "1"}, {"bridge_decay_frames", "-1"}}).ok());
  // On by default for the offline default method only.
  auto local = MakeSolver("local_low_rank");
  ASSERT_TRUE(local.ok());
  EXPECT_EQ((*local)->name().rfind("bridge+", 0), 0u) << (*local)->name();
  auto off = MakeSolver("local_low_rank", {{"bridge", "0"}});
  ASSERT_TRUE(off.ok());
  EXPECT_NE((*off)->name().rfind("bridge+", 0), 0u) << (*off)->name();
}

}  // namespace
}  // namespace mend::streaming::solvers
