// Per-frame cost of the streaming engine (issue: per-frame work p99 under
// 50 us for 41 markers, window 240, rank up to 20, on one core).
//
// BM_SessionPush: one Push (and the emission it triggers) on a synthetic body
// of rigid segments with a rolling set of gaps, swept over marker count,
// window length and rank cap. Background solves are run off the timed region
// (as mendd runs them on another thread) so the figure is the per-frame path
// alone. BM_WindowSolve: one background window solve.
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "streaming/session.h"

namespace mend::streaming {
namespace {

Motion SyntheticBody(int frames, int markers, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 60.0);
  Motion motion;
  motion.rate_hz = 120.0;
  motion.labels.resize(markers);
  motion.Resize(frames, markers);
  const int segments = (markers + 3) / 4;
  std::vector<Eigen::Vector3d> local(markers), centre(segments), axis(segments);
  for (int s = 0; s < segments; ++s) {
    centre[s] = Eigen::Vector3d(n(rng) * 4, n(rng) * 4, 900 + n(rng) * 4);
    axis[s] = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  }
  for (int m = 0; m < markers; ++m) local[m] = Eigen::Vector3d(n(rng), n(rng), n(rng));
  for (int f = 0; f < frames; ++f) {
    const double t = f / 120.0;
    const Eigen::Matrix3d body = Eigen::AngleAxisd(0.8 * t, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    for (int m = 0; m < markers; ++m) {
      const int s = m / 4;
      const Eigen::Matrix3d seg = Eigen::AngleAxisd(0.9 * std::sin(2.0 * t + s), axis[s]).toRotationMatrix();
      motion.position_mm.block<1, 3>(f, 3 * m) =
          (body * (centre[s] + seg * local[m]) + Eigen::Vector3d(600.0 * t, 0, 0)).transpose();
      // Rolling gaps: about 10% of marker-frames missing, in runs of 60 frames.
      motion.observed(f, m) = ((f / 60 + m * 7) % 10) != 0;
    }
  }
  return motion;
}

void BM_SessionPush(benchmark::State& state) {
  const int markers = static_cast<int>(state.range(0));
  SessionOptions o;
  o.window_frames = static_cast<int>(state.range(1));
  o.max_rank = static_cast<int>(state.range(2));
  o.lookahead_frames = 0;
  const int frames = 4000;
  Motion motion = SyntheticBody(frames, markers, 7);
  StreamInfo info{"bench", "", motion.labels, 120.0, {}};
  auto session = Session::Create(info, o);
  if (!session.ok()) {
    state.SkipWithError(session.status().message().c_str());
    return;
  }
  std::vector<RepairedFrame> out;
  int f = 0;
  for (auto _ : state) {
    out.clear();
    benchmark::DoNotOptimize((*session)->Push(motion.FrameAt(f % frames), &out));
    state.PauseTiming();
    if (auto job = (*session)->TakeWindowSolve()) {
      job->Run();
      (*session)->AdoptWindowSolve(std::move(job));
    }
    if (++f % frames == 0) (*session)->Reset();
    state.ResumeTiming();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SessionPush)
    ->ArgNames({"markers", "window", "rank"})
    ->ArgsProduct({{20, 41, 80}, {120, 240, 1200}, {5, 20, 30}})
    ->Unit(benchmark::kMicrosecond);

void BM_WindowSolve(benchmark::State& state) {
  const int markers = static_cast<int>(state.range(0));
  SessionOptions o;
  o.window_frames = static_cast<int>(state.range(1));
  o.max_rank = 20;
  Motion motion = SyntheticBody(o.window_frames + 10, markers, 9);
  StreamInfo info{"bench", "", motion.labels, 120.0, {}};
  auto session = Session::Create(info, o);
  std::vector<RepairedFrame> out;
  for (int f = 0; f < motion.frame_count(); ++f) (void)(*session)->Push(motion.FrameAt(f), &out);
  for (auto _ : state) {
    state.PauseTiming();
    (*session)->Reset();
    for (int f = 0; f < motion.frame_count(); ++f) (void)(*session)->Push(motion.FrameAt(f), &out);
    auto job = (*session)->TakeWindowSolve();
    state.ResumeTiming();
    if (job) job->Run();
  }
}
BENCHMARK(BM_WindowSolve)
    ->ArgNames({"markers", "window"})
    ->ArgsProduct({{20, 41, 80}, {240, 1200}})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace mend::streaming

BENCHMARK_MAIN();
