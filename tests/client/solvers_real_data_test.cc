// The matrix-completion window solvers on real recordings: gaps cut into
// complete data (streaming/occlusion.h protocols), filled, scored against the
// original. The bundled 85_02 recording runs in the normal suite; the cost of
// every method on the whole HDM recording (time and peak memory, one child
// process per method) is the "Slow" test, which prints a table and asserts
// only memory, accuracy and the absence of NaN (never a time).
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "client/motion_io.h"
#include "streaming/metrics.h"
#include "streaming/occlusion.h"
#include "streaming/skeleton.h"
#include "streaming/solvers/registry.h"

namespace mend::client {
namespace {

using streaming::Mask;
using streaming::Motion;
using streaming::OcclusionProtocol;
using namespace streaming::solvers;

Motion Load(const std::string& path) {
  auto m = ReadMotion(path);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  if (!m.ok()) return Motion{};
  DropUnlabelledChannels(&*m);
  return std::move(*m);
}

const std::string k8502 = MEND_SOURCE_DIR "/data/85_02.c3d";
const std::string kHdm = MEND_SOURCE_DIR "/../shared/data/HDM_mm_01-02_03_120.c3d";

struct Cut {
  Eigen::MatrixXd x;
  Mask mask;
};

Cut CutGaps(const Motion& truth, OcclusionProtocol protocol, uint64_t seed) {
  Cut c;
  auto mask = streaming::CutOcclusions(truth.observed, truth.rate_hz, protocol, seed);
  EXPECT_TRUE(mask.ok()) << mask.status().ToString();
  c.mask = *mask;
  c.x = truth.position_mm;
  for (int f = 0; f < c.x.rows(); ++f)
    for (int m = 0; m < truth.marker_count(); ++m)
      if (!c.mask(f, m)) c.x.block(f, 3 * m, 1, 3).setZero();
  return c;
}

double MeanError(const Motion& truth, const Mask& mask, const Eigen::MatrixXd& filled) {
  return streaming::MeasureFill(truth, mask, filled, {}).mean_mm;
}

WindowSolution MustSolve(const std::string& name, const SolverParams& params, const Eigen::MatrixXd& x,
                         const Mask& mask) {
  auto solver = MakeSolver(name, params);
  EXPECT_TRUE(solver.ok()) << solver.status().ToString();
  if (!solver.ok()) return {};
  auto r = (*solver)->Solve(WindowProblem(x, mask));
  EXPECT_TRUE(r.ok()) << r.status().ToString();
  return r.ok() ? std::move(*r) : WindowSolution{};
}

void ExpectBeatsLinearOnLongGaps(const std::vector<std::string>& names) {
  const Motion truth = Load(k8502);
  ASSERT_EQ(truth.frame_count(), 810);
  const Cut cut = CutGaps(truth, OcclusionProtocol::kLong, 1);
  const double linear = MeanError(truth, cut.mask, InterpolateGaps(cut.x, cut.mask));
  for (const std::string& name : names) {
    const WindowSolution s = MustSolve(name, {}, cut.x, cut.mask);
    ASSERT_TRUE(s.completed_mm.allFinite()) << name;
    const double e = MeanError(truth, cut.mask, s.completed_mm);
    EXPECT_LT(e, 0.5 * linear) << name << ": " << e << " mm vs linear " << linear << " mm";
    for (int f = 0; f < cut.x.rows(); ++f) {
      for (int m = 0; m < truth.marker_count(); ++m) {
        if (!cut.mask(f, m)) continue;
        ASSERT_EQ(s.completed_mm.block(f, 3 * m, 1, 3), cut.x.block(f, 3 * m, 1, 3)) << name;
      }
    }
  }
}

TEST(SolversOnRealData, SoftImputeBeatsLinearInterpolationOnLongGaps) { ExpectBeatsLinearOnLongGaps({"soft_impute"}); }

TEST(SolversOnRealDataSlow, MatrixMethodsBeatLinearInterpolationOnLongGaps) {
  ExpectBeatsLinearOnLongGaps({"schatten_p", "smooth_low_rank", "local_low_rank"});
}

TEST(SolversOnRealDataSlow, LocalModelFillsABurstOfMissingMarkers) {
  const Motion truth = Load(k8502);
  const Cut cut = CutGaps(truth, OcclusionProtocol::kBurst, 2);
  const double linear = MeanError(truth, cut.mask, InterpolateGaps(cut.x, cut.mask));
  const WindowSolution s = MustSolve("local_low_rank", {}, cut.x, cut.mask);
  EXPECT_TRUE(s.completed_mm.allFinite());
  EXPECT_LT(MeanError(truth, cut.mask, s.completed_mm), 0.5 * linear);
}

TEST(SolversOnRealData, StreamingWindowWithWarmStart) {
  // A 480-frame window, re-solved one second later warm-started from the
  // overlap of the previous completion: the re-anchoring pattern of a session.
  const Motion truth = Load(k8502);
  const Cut cut = CutGaps(truth, OcclusionProtocol::kShort, 3);
  const Eigen::MatrixXd x0 = cut.x.middleRows(0, 480), x1 = cut.x.middleRows(120, 480);
  const Mask m0 = cut.mask.middleRows(0, 480), m1 = cut.mask.middleRows(120, 480);
  auto solver = MakeSolver("soft_impute");
  ASSERT_TRUE(solver.ok());
  auto first = (*solver)->Solve(WindowProblem(x0, m0));
  ASSERT_TRUE(first.ok());
  WarmStart warm;
  warm.completed_mm = InterpolateGaps(x1, m1);
  warm.completed_mm.topRows(360) = first->completed_mm.bottomRows(360);
  WindowProblem p(x1, m1);
  p.warm_start = &warm;
  auto second = (*solver)->Solve(p);
  auto cold = (*solver)->Solve(WindowProblem(x1, m1));
  ASSERT_TRUE(second.ok() && cold.ok());
  EXPECT_TRUE(second->completed_mm.allFinite());
  EXPECT_LT(second->summary.iterations, cold->summary.iterations);
  Motion window;
  window.labels = truth.labels;
  window.rate_hz = truth.rate_hz;
  window.position_mm = truth.position_mm.middleRows(120, 480);
  window.observed = truth.observed.middleRows(120, 480);
  const double linear = MeanError(window, m1, InterpolateGaps(x1, m1));
  EXPECT_LT(MeanError(window, m1, second->completed_mm), linear);
}

TEST(SolversOnRealData, RobustFlagsInjectedSpikesAndLittleElse) {
  const Motion truth = Load(k8502);
  Eigen::MatrixXd x = truth.position_mm;
  Mask spikes = Mask::Constant(truth.frame_count(), truth.marker_count(), false);
  for (int k = 0; k < 20; ++k) {
    const int f = 37 * k + 11, m = (7 * k + 3) % truth.marker_count();
    x.block(f, 3 * m, 1, 3) += Eigen::RowVector3d(180.0, -120.0, 90.0);
    spikes(f, m) = true;
  }
  const WindowSolution s = MustSolve("robust", {{"override_observed", "1"}}, x, truth.observed);
  ASSERT_EQ(s.summary.overridden.rows(), truth.frame_count());
  const Mask& o = s.summary.overridden;
  EXPECT_EQ((o && spikes).count(), spikes.count()) << s.summary.notes;
  EXPECT_LT((o && !spikes).count(), truth.observed.count() / 200) << s.summary.notes;
  // Replaced spikes land near the clean data.
  double worst = 0;
  for (int f = 0; f < x.rows(); ++f)
    for (int m = 0; m < truth.marker_count(); ++m)
      if (spikes(f, m) && o(f, m))
        worst = std::max(worst, (s.completed_mm.block(f, 3 * m, 1, 3) - truth.position_mm.block(f, 3 * m, 1, 3)).norm());
  EXPECT_LT(worst, 60.0);
}

TEST(SolversOnRealData, NonConvergingSolverSaysSo) {
  const Motion truth = Load(k8502);
  const Cut cut = CutGaps(truth, OcclusionProtocol::kLong, 4);
  for (const auto& [name, params] : std::vector<std::pair<std::string, SolverParams>>{
           {"svt", {{"max_iterations", "3"}}},
           {"soft_impute", {{"max_iterations", "2"}, {"tolerance", "1e-12"}}},
           {"truncated_nuclear", {{"max_inner_iterations", "2"}, {"outer_iterations", "1"}}}}) {
    const WindowSolution s = MustSolve(name, params, cut.x, cut.mask);
    EXPECT_EQ(s.summary.termination, Termination::kMaxIterations) << name;
    EXPECT_FALSE(s.summary.converged) << name;
    EXPECT_TRUE(s.completed_mm.allFinite()) << name;
  }
}

TEST(SolversOnRealData, EstimatedSkeletonHoldsOnTheRecording) {
  const Motion truth = Load(k8502);
  const auto bones = streaming::EstimateSkeleton(truth);
  ASSERT_GE(bones.size(), static_cast<size_t>(truth.marker_count() / 2));
  for (const auto& b : bones) {
    EXPECT_LE(b.std_mm, 6.0);
    EXPECT_GT(b.bone.length_mm, 10.0);
    EXPECT_LT(b.bone.length_mm, 600.0);
  }
}

// ---- Cost of every method on the whole HDM recording ----

struct Cost {
  double whole_s = 0, window_s = 0, whole_error_mm = 0, window_error_mm = 0;
  int iterations = 0;
  char termination[24] = {};
  bool finite = false;
};

// Runs in a child process, so its peak memory is its own.
Cost Measure(const std::string& name, const Motion& truth, const Cut& cut) {
  Cost c;
  auto solver = MakeSolver(name);
  if (!solver.ok()) return c;
  auto t0 = std::chrono::steady_clock::now();
  auto whole = (*solver)->Solve(WindowProblem(cut.x, cut.mask));
  auto t1 = std::chrono::steady_clock::now();
  if (!whole.ok()) return c;
  c.whole_s = std::chrono::duration<double>(t1 - t0).count();
  c.whole_error_mm = MeanError(truth, cut.mask, whole->completed_mm);
  c.iterations = whole->summary.iterations;
  std::snprintf(c.termination, sizeof c.termination, "%s", TerminationName(whole->summary.termination));
  // A 480-frame streaming window (4 s at 120 Hz) around the middle.
  const int start = 1500, frames = 480;
  const Eigen::MatrixXd xw = cut.x.middleRows(start, frames);
  const Mask mw = cut.mask.middleRows(start, frames);
  t0 = std::chrono::steady_clock::now();
  auto window = (*solver)->Solve(WindowProblem(xw, mw));
  t1 = std::chrono::steady_clock::now();
  if (!window.ok()) return c;
  c.window_s = std::chrono::duration<double>(t1 - t0).count();
  Motion tw;
  tw.labels = truth.labels;
  tw.rate_hz = truth.rate_hz;
  tw.position_mm = truth.position_mm.middleRows(start, frames);
  tw.observed = truth.observed.middleRows(start, frames);
  c.window_error_mm = (mw.count() < tw.observed.count()) ? MeanError(tw, mw, window->completed_mm) : 0.0;
  c.finite = whole->completed_mm.allFinite() && window->completed_mm.allFinite();
  return c;
}

TEST(SolverCostSlow, EveryMethodOnTheWholeHdmRecordingAndAStreamingWindow) {
  if (access(kHdm.c_str(), R_OK) != 0) GTEST_SKIP() << "no " << kHdm;
  const Motion truth = Load(kHdm);
  ASSERT_EQ(truth.frame_count(), 3990);
  ASSERT_EQ(truth.marker_count(), 41);
  const Cut cut = CutGaps(truth, OcclusionProtocol::kLong, 1);
  std::printf("HDM_mm_01-02_03_120 (3990 frames, 41 markers), protocol long, seed 1\n");
  std::printf("%-22s %9s %9s %9s %10s %10s %7s %s\n", "method", "whole s", "480f s", "peak MiB", "whole mm",
              "window mm", "iters", "termination");
  for (const SolverInfo& info : ListSolvers()) {
    int fds[2];
    ASSERT_EQ(pipe(fds), 0);
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      close(fds[0]);
      const Cost c = Measure(info.name, truth, cut);
      const ssize_t written = write(fds[1], &c, sizeof c);
      _exit(written == static_cast<ssize_t>(sizeof c) ? 0 : 1);
    }
    close(fds[1]);
    Cost c;
    const ssize_t got = read(fds[0], &c, sizeof c);
    close(fds[0]);
    int status = 0;
    rusage usage{};
    ASSERT_EQ(wait4(pid, &status, 0, &usage), pid);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << info.name << " child failed";
    ASSERT_EQ(got, static_cast<ssize_t>(sizeof c)) << info.name;
    const double peak_mib = usage.ru_maxrss / 1024.0;  // ru_maxrss is in KiB on Linux
    std::printf("%-22s %9.2f %9.3f %9.0f %10.2f %10.2f %7d %s\n", info.name.c_str(), c.whole_s, c.window_s,
                peak_mib, c.whole_error_mm, c.window_error_mm, c.iterations, c.termination);
    std::fflush(stdout);
    EXPECT_TRUE(c.finite) << info.name;
    EXPECT_LT(peak_mib, 4096.0) << info.name;
    EXPECT_TRUE(std::isfinite(c.whole_error_mm)) << info.name;
  }
}

}  // namespace
}  // namespace mend::client
