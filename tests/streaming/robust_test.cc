#include "streaming/solvers/robust.h"

#include <gtest/gtest.h>

#include "streaming/solvers/registry.h"
#include "tests/streaming/solver_test_util.h"

namespace mend::streaming::solvers {
namespace {

using namespace mend::streaming::testing;

struct Corrupted {
  Eigen::MatrixXd clean, x;
  Mask mask, corrupted;
};

// Low-rank data with gaps, 12 single-frame spikes of 150-250 mm and one pair
// of markers whose labels are swapped for 15 frames.
Corrupted MakeCorrupted() {
  Corrupted c;
  c.clean = LowRankWindow(300, 12, 3, 31);
  c.mask = CutGaps(300, 12, 4, 40, 32);
  c.x = Hide(c.clean, c.mask);
  c.corrupted = Mask::Constant(300, 12, false);
  std::mt19937_64 rng(33);
  int spikes = 0;
  while (spikes < 12) {
    const int f = 5 + static_cast<int>(rng() % 290), m = static_cast<int>(rng() % 12);
    if (!c.mask(f, m) || c.corrupted(f, m)) continue;
    const double size = 150.0 + 100.0 * (rng() % 100) / 100.0;
    c.x.block(f, 3 * m, 1, 3) += Eigen::RowVector3d(size, -0.5 * size, 0.3 * size);
    c.corrupted(f, m) = true;
    ++spikes;
  }
  for (int f = 200; f < 215; ++f) {
    if (!c.mask(f, 2) || !c.mask(f, 7)) continue;
    const Eigen::RowVector3d a = c.x.block(f, 6, 1, 3);
    c.x.block(f, 6, 1, 3) = c.x.block(f, 21, 1, 3);
    c.x.block(f, 21, 1, 3) = a;
    c.corrupted(f, 2) = c.corrupted(f, 7) = true;
  }
  return c;
}

TEST(Robust, DetectsAndReplacesSpikesAndSwappedMarkersWhenAsked) {
  const Corrupted c = MakeCorrupted();
  auto solver = MakeSolver("robust", {{"rigid", "0"}, {"override_observed", "1"}});
  ASSERT_TRUE(solver.ok()) << solver.status().ToString();
  EXPECT_TRUE((*solver)->may_override_observed());
  auto r = (*solver)->Solve(WindowProblem(c.x, c.mask));
  ASSERT_TRUE(r.ok());
  const Mask& o = r->summary.overridden;
  ASSERT_EQ(o.rows(), 300);
  ASSERT_EQ(o.cols(), 12);
  const int hits = static_cast<int>((o && c.corrupted).count());
  const int false_alarms = static_cast<int>((o && !c.corrupted).count());
  EXPECT_EQ(hits, c.corrupted.count()) << "every corrupted marker-frame is overridden";
  EXPECT_LE(false_alarms, 3);
  EXPECT_FALSE((o && !c.mask).any()) << "only observed entries can be overridden";
  // Overridden entries are close to the clean data; the rest are bit for bit.
  for (int f = 0; f < 300; ++f) {
    for (int m = 0; m < 12; ++m) {
      if (!c.mask(f, m)) continue;
      if (o(f, m)) {
        EXPECT_LT((r->completed_mm.block(f, 3 * m, 1, 3) - c.clean.block(f, 3 * m, 1, 3)).norm(), 30.0);
      } else {
        for (int k = 0; k < 3; ++k) ASSERT_EQ(r->completed_mm(f, 3 * m + k), c.x(f, 3 * m + k));
      }
    }
  }
}

TEST(Robust, KeepsObservedEntriesUnlessAskedButStillFillsGapsRobustly) {
  const Corrupted c = MakeCorrupted();
  auto robust = MakeSolver("robust", {{"rigid", "0"}});
  auto plain = MakeSolver("smooth_low_rank", {{"rigid", "0"}});
  ASSERT_TRUE(robust.ok() && plain.ok());
  EXPECT_FALSE((*robust)->may_override_observed());
  auto r = (*robust)->Solve(WindowProblem(c.x, c.mask));
  auto p = (*plain)->Solve(WindowProblem(c.x, c.mask));
  ASSERT_TRUE(r.ok() && p.ok());
  EXPECT_EQ(r->summary.overridden.size(), 0);
  for (int f = 0; f < 300; ++f)
    for (int m = 0; m < 12; ++m)
      if (c.mask(f, m)) {
        ASSERT_EQ(r->completed_mm.block(f, 3 * m, 1, 3), c.x.block(f, 3 * m, 1, 3));
      }
  EXPECT_LT(MissingMeanError(r->completed_mm, c.clean, c.mask), MissingMeanError(p->completed_mm, c.clean, c.mask));
  EXPECT_NE(r->summary.notes.find("outliers"), std::string::npos);
}

TEST(Robust, RunsOnCompleteWindowsWhenOverriding) {
  Corrupted c = MakeCorrupted();
  const Mask all = Mask::Constant(300, 12, true);
  Eigen::MatrixXd x = c.clean;
  x.block(100, 9, 1, 3) += Eigen::RowVector3d(300, 0, 0);
  auto solver = MakeSolver("robust", {{"rigid", "0"}, {"override_observed", "1"}});
  ASSERT_TRUE(solver.ok());
  auto r = (*solver)->Solve(WindowProblem(x, all));
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->summary.overridden.rows(), 300);
  EXPECT_TRUE(r->summary.overridden(100, 3));
  EXPECT_NE(r->summary.termination, Termination::kNothingMissing);
}

}  // namespace
}  // namespace mend::streaming::solvers
