// Per-frame cost of the streaming engine (issue: per-frame work p99 under
// 50 us for 41 markers, window 240, rank up to 20, on one core; a replayed
// 41-marker stream sustains at least 20,000 frames/s; window solves in the
// background never raise the per-frame p99).
//
// Every benchmark here replays a whole recording through one Session per
// iteration and times each frame's work on the session's thread on its own
// (steady clock): Push, plus taking a due window solve (a copy of the window)
// and adopting a finished one, which is what a mendd worker does per frame.
// The counters are quantiles over every frame of every iteration:
//   p50_us, p99_us, p999_us, max_us  per-frame work
//   frames_per_s                     frames / (sum of per-frame work, Prepare's
//                                    and Warm's included): the rate one core sustains
//                                    through the engine
// The reported Time is the per-frame work of one whole replay (Prepare's and
// Warm's included).
//
// "prepare" argument (BM_RecordingReplay, BM_RecordingReplayPaced): 1 calls
// Session::Prepare after each frame, outside the timed region, as mendd does
// once it has handed the frame's output to its publisher: the next frame's
// local fits are made then, so the frame that triggers that emission does not
// wait for them (the output is the same to the bit). p50_us .. max_us are
// then the frame's own work, what delays its publication; work_p99_us is the
// p99 of that plus the Prepare after it, prepare_p99_us Prepare's alone.
// 2 (BM_RecordingReplayPaced only) also calls Session::Warm kWarmLeadUs
// before each frame is due, timed apart (warm_p99_us), and sleeps until the
// frame: as mendd does with --warm-lead-us (the default), so the frame finds
// its emission's code and data in the caches.
//
// Where the window solve runs ("solves" argument):
//   0  inline on the session thread between frames, outside the timed region
//      (the per-frame path alone; deterministic, as mend fill runs it)
//   1  on a second thread at nice 10 while frames go on, adopted when it comes
//      back (as mendd runs it: --solve-threads). A replay runs far faster than
//      capture, so a solve not back by its adoption frame is waited for,
//      untimed (mendd --late-solves wait): the engine then does the same work
//      as in mode 0 and the two modes' tails compare the per-frame path alone
//      against the per-frame path with a solve running on the other core.
//
// BM_SessionPush: synthetic body of rigid segments with rolling gaps, swept
// over marker count (20-80), window length (120-1200) and rank cap (5-30).
// BM_RecordingReplay: the bundled 41-marker CMU recording 85_02.c3d (120 Hz)
// with a seeded occlusion protocol cut in, at the daemon's default timing
// (window 10 s) and at window 240, lookahead 0 and 250 ms.
// BM_RecordingReplayPaced: the same at the recording's rate (frames 1 / 120 s
// apart, as from a capture system), window 240, lookahead 250 ms.
// BM_WindowSolve: one background window solve.
#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <map>
#include <mutex>
#include <random>
#include <thread>

#include "client/motion_io.h"
#include "streaming/occlusion.h"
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

// One thread running window solves at low priority, one job at a time (the
// Session has at most one outstanding).
class BackgroundSolver {
 public:
  BackgroundSolver() : thread_([this] { Loop(); }) {}
  ~BackgroundSolver() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  void Submit(std::unique_ptr<WindowSolveJob> job) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      todo_ = std::move(job);
    }
    cv_.notify_all();
  }
  std::unique_ptr<WindowSolveJob> TakeDone() {
    std::lock_guard<std::mutex> lock(mu_);
    return std::move(done_);
  }
  // Waits for the job in flight (between iterations, untimed).
  std::unique_ptr<WindowSolveJob> WaitDone() {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return !todo_ && !running_; });
    return std::move(done_);
  }

 private:
  void Loop() {
    (void)setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
    std::unique_lock<std::mutex> lock(mu_);
    for (;;) {
      cv_.wait(lock, [&] { return stop_ || todo_; });
      if (stop_) return;
      std::unique_ptr<WindowSolveJob> job = std::move(todo_);
      running_ = true;
      lock.unlock();
      job->Run();
      lock.lock();
      running_ = false;
      done_ = std::move(job);
      cv_.notify_all();
    }
  }

  std::mutex mu_;
  std::condition_variable cv_;
  std::unique_ptr<WindowSolveJob> todo_, done_;
  bool running_ = false;
  bool stop_ = false;
  std::thread thread_;
};

double Quantile(std::vector<double>* v, double q) {
  if (v->empty()) return 0.0;
  const size_t k = std::min(v->size() - 1, static_cast<size_t>(q * static_cast<double>(v->size())));
  std::nth_element(v->begin(), v->begin() + static_cast<std::ptrdiff_t>(k), v->end());
  return (*v)[k];
}

// How long before a frame is due BM_RecordingReplayPaced's prepare:2 warms
// the session (mendd's default --warm-lead-us).
constexpr int kWarmLeadUs = 500;

// Replays `motion` through a fresh session once per iteration; see the file
// comment for what is timed and reported.
void RunReplay(benchmark::State& state, const Motion& motion, const SessionOptions& options,
               bool background, bool paced = false, int prepare = 0) {
  StreamInfo info{"bench", "", motion.labels, motion.rate_hz, motion.skeleton};
  auto session = Session::Create(info, options);
  if (!session.ok()) {
    state.SkipWithError(session.status().message().c_str());
    return;
  }
  std::vector<Frame> frames;
  frames.reserve(static_cast<size_t>(motion.frame_count()));
  for (int f = 0; f < motion.frame_count(); ++f) frames.push_back(motion.FrameAt(f));
  std::vector<double> per_frame_us, prepare_us, work_us, warm_us;
  per_frame_us.reserve(frames.size() * 4);
  if (prepare) {
    prepare_us.reserve(frames.size() * 4);
    work_us.reserve(frames.size() * 4);
  }
  std::unique_ptr<BackgroundSolver> solver;
  if (background) solver = std::make_unique<BackgroundSolver>();
  std::vector<RepairedFrame> out;
  out.reserve(4);
  uint64_t published = 0;
  uint64_t fills[11] = {};  // local, global, hold fills; solves adopted, late; local, quick fits, fits ahead, short-gap, causal-gap fits; refits waited
  uint64_t longest_wait = 0;
  uint64_t prepared[4] = {};  // fits Prepare made, and those taken; and for a gap's return on the next frame
  using Clock = std::chrono::steady_clock;
  for (auto _ : state) {
    double replay_us = 0.0;
    bool in_flight = false;
    uint64_t adopt_at = 0;
    const Clock::time_point replay_start = Clock::now();
    size_t index = 0;
    for (const Frame& frame : frames) {
      if (paced) {  // untimed: the frame's time in the recording, as a capture system sends it
        const Clock::time_point due = replay_start + std::chrono::duration_cast<Clock::duration>(
                                                         std::chrono::duration<double>(double(index) / motion.rate_hz));
        if (prepare == 2 && index > 0) {
          std::this_thread::sleep_until(due - std::chrono::microseconds(kWarmLeadUs));
          const Clock::time_point w0 = Clock::now();
          (*session)->Warm();
          warm_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - w0).count());
          replay_us += warm_us.back();
        }
        std::this_thread::sleep_until(due);
      }
      ++index;
      out.clear();
      if (background && in_flight && frame.sequence >= adopt_at) {  // untimed wait, see file comment
        if (auto done = solver->WaitDone()) (*session)->AdoptWindowSolve(std::move(done));
        in_flight = false;
      }
      const Clock::time_point t0 = Clock::now();
      const Status st = (*session)->Push(frame, &out);
      std::unique_ptr<WindowSolveJob> job;
      if (background) {
        if (in_flight) {
          if (auto done = solver->TakeDone()) {
            (*session)->AdoptWindowSolve(std::move(done));
            in_flight = false;
          }
        }
        if (!in_flight) {
          if ((job = (*session)->TakeWindowSolve())) {
            adopt_at = job->adopt_at_frame();
            solver->Submit(std::move(job));
            in_flight = true;
          }
        }
      } else {
        job = (*session)->TakeWindowSolve();
      }
      const double us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
      if (job) {  // inline mode: run it untimed
        job->Run();
        (*session)->AdoptWindowSolve(std::move(job));
      }
      if (!st.ok()) {
        state.SkipWithError(st.message().c_str());
        return;
      }
      per_frame_us.push_back(us);
      replay_us += us;
      if (prepare) {  // timed apart: after the frame's output is out
        const Clock::time_point p0 = Clock::now();
        (*session)->Prepare();
        const double pus = std::chrono::duration<double, std::micro>(Clock::now() - p0).count();
        prepare_us.push_back(pus);
        work_us.push_back(us + pus);
        replay_us += pus;
      }
      published += out.size();
      benchmark::DoNotOptimize(out.data());
    }
    if (in_flight) {
      if (auto done = solver->WaitDone()) (*session)->AdoptWindowSolve(std::move(done));
    }
    out.clear();
    (*session)->Flush(&out);
    published += out.size();
    const SessionCounters& c = (*session)->counters();
    fills[0] += c.local_fills;
    fills[1] += c.global_fills;
    fills[2] += c.hold_fills;
    fills[3] += c.solves_adopted;
    fills[4] += c.solves_late;
    fills[5] += c.local_fits;
    fills[6] += c.quick_fits;
    fills[7] += c.fits_ahead;
    fills[8] += c.short_gap_fits;
    fills[9] += c.causal_gap_fits;
    fills[10] += c.refits_waited;
    longest_wait = std::max(longest_wait, c.longest_refit_wait);
    prepared[0] += c.prepared_fits;
    prepared[1] += c.prepared_fits_taken;
    prepared[2] += c.prepared_return_fits;
    prepared[3] += c.prepared_return_fits_taken;
    (*session)->Reset();
    state.SetIterationTime(replay_us * 1e-6);
  }
  state.SetItemsProcessed(static_cast<int64_t>(per_frame_us.size()));
  double total = 0.0;
  for (double us : per_frame_us) total += us;
  for (double us : prepare_us) total += us;
  for (double us : warm_us) total += us;
  if (prepare) {
    state.counters["prepare_p99_us"] = Quantile(&prepare_us, 0.99);
    state.counters["work_p99_us"] = Quantile(&work_us, 0.99);
  }
  if (!warm_us.empty()) state.counters["warm_p99_us"] = Quantile(&warm_us, 0.99);
  state.counters["frames_per_s"] = total > 0 ? 1e6 * static_cast<double>(per_frame_us.size()) / total : 0.0;
  state.counters["p50_us"] = Quantile(&per_frame_us, 0.50);
  state.counters["p99_us"] = Quantile(&per_frame_us, 0.99);
  state.counters["p999_us"] = Quantile(&per_frame_us, 0.999);
  state.counters["max_us"] = per_frame_us.empty() ? 0.0 : *std::max_element(per_frame_us.begin(), per_frame_us.end());
  state.counters["published"] = static_cast<double>(published) / std::max<double>(1.0, static_cast<double>(state.iterations()));
  const double iterations = static_cast<double>(std::max<benchmark::IterationCount>(1, state.iterations()));
  state.counters["local_fills"] = static_cast<double>(fills[0]) / iterations;
  state.counters["global_fills"] = static_cast<double>(fills[1]) / iterations;
  state.counters["hold_fills"] = static_cast<double>(fills[2]) / iterations;
  state.counters["solves"] = static_cast<double>(fills[3]) / iterations;
  state.counters["solves_late"] = static_cast<double>(fills[4]) / iterations;
  state.counters["local_fits"] = static_cast<double>(fills[5]) / iterations;
  state.counters["quick_fits"] = static_cast<double>(fills[6]) / iterations;
  state.counters["fits_ahead"] = static_cast<double>(fills[7]) / iterations;
  state.counters["short_gap_fits"] = static_cast<double>(fills[8]) / iterations;
  state.counters["causal_gap_fits"] = static_cast<double>(fills[9]) / iterations;
  state.counters["refits_waited"] = static_cast<double>(fills[10]) / iterations;
  state.counters["longest_refit_wait"] = static_cast<double>(longest_wait);
  if (prepare) {
    state.counters["prepared_fits"] = static_cast<double>(prepared[0]) / iterations;
    state.counters["prepared_taken"] = static_cast<double>(prepared[1]) / iterations;
    state.counters["return_fits"] = static_cast<double>(prepared[2]) / iterations;
    state.counters["return_taken"] = static_cast<double>(prepared[3]) / iterations;
  }
}

void BM_SessionPush(benchmark::State& state) {
  const int markers = static_cast<int>(state.range(0));
  SessionOptions o;
  o.window_frames = static_cast<int>(state.range(1));
  o.max_rank = static_cast<int>(state.range(2));
  o.lookahead_frames = 0;
  static std::map<int, Motion> bodies;
  auto it = bodies.find(markers);
  if (it == bodies.end()) it = bodies.emplace(markers, SyntheticBody(2400, markers, 7)).first;
  RunReplay(state, it->second, o, state.range(3) != 0);
}
BENCHMARK(BM_SessionPush)
    ->ArgNames({"markers", "window", "rank", "solves"})
    ->ArgsProduct({{20, 41, 80}, {120, 240, 1200}, {5, 20, 30}, {0}})
    ->Args({41, 240, 20, 1})
    ->Args({41, 1200, 20, 1})
    ->Args({80, 1200, 30, 1})
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond);

// 85_02.c3d with a protocol cut in (seed 1). range(0): protocol index
// (short, long, burst, edge, flicker); range(1): window frames; range(2):
// lookahead frames; range(3): solves mode. `paced`: frames at the
// recording's rate (BM_RecordingReplayPaced).
void RecordingReplay(benchmark::State& state, bool paced) {
  static Result<Motion> truth = client::ReadMotion(std::string(MEND_SOURCE_DIR) + "/data/85_02.c3d");
  if (!truth.ok()) {
    state.SkipWithError(truth.status().message().c_str());
    return;
  }
  const auto protocol = AllOcclusionProtocols().at(static_cast<size_t>(state.range(0)));
  Motion cut = *truth;
  auto mask = CutOcclusions(truth->observed, truth->rate_hz, protocol, 1);
  if (!mask.ok()) {
    state.SkipWithError(mask.status().message().c_str());
    return;
  }
  cut.observed = *mask;
  SessionOptions o;
  o.window_frames = static_cast<int>(state.range(1));
  o.lookahead_frames = static_cast<int>(state.range(2));
  state.SetLabel(std::string(OcclusionProtocolName(protocol)) + ", " +
                 std::to_string(cut.marker_count()) + " markers, " + std::to_string(cut.frame_count()) + " frames");
  RunReplay(state, cut, o, state.range(3) != 0, paced, static_cast<int>(state.range(4)));
}

void BM_RecordingReplay(benchmark::State& state) { RecordingReplay(state, false); }
BENCHMARK(BM_RecordingReplay)
    ->ArgNames({"protocol", "window", "lookahead", "solves", "prepare"})
    ->ArgsProduct({{0, 1, 2, 4}, {240, 1200}, {0, 30}, {0, 1}, {0}})
    ->Args({3, 240, 30, 0, 0})
    ->ArgsProduct({{0, 1, 2, 3, 4}, {240}, {30}, {0}, {1}})
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond);

// The same replay at the recording's rate (120 Hz, 6.75 s a replay, one
// iteration), as mendd sees frames from a capture system: the engine idles
// between frames, and a window solve on the other core (solves:1) overlaps
// the one or two frames its milliseconds span, not up to the 30 frames of its
// adoption delay as at full speed.
// Compare solves:1 with solves:0 here, not with the full-speed rows: idle
// between frames, each frame finds colder caches.
void BM_RecordingReplayPaced(benchmark::State& state) { RecordingReplay(state, true); }
BENCHMARK(BM_RecordingReplayPaced)
    ->ArgNames({"protocol", "window", "lookahead", "solves", "prepare"})
    ->ArgsProduct({{0, 1, 2, 4}, {240}, {30}, {0, 1}, {0, 1, 2}})
    ->Iterations(1)
    ->UseManualTime()
    ->Unit(benchmark::kMillisecond);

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

// A solve in a running stream: the one after the first, `solve_interval_frames`
// later, when most of the window's chunks were already summed by the solve
// before (FrameChunk::WholePairs). BM_WindowSolve is a stream's first solve.
void BM_WindowSolveSliding(benchmark::State& state) {
  const int markers = static_cast<int>(state.range(0));
  SessionOptions o;
  o.window_frames = static_cast<int>(state.range(1));
  o.max_rank = 20;
  const int first = o.window_frames + 10;
  Motion motion = SyntheticBody(first + o.solve_interval_frames, markers, 9);
  StreamInfo info{"bench", "", motion.labels, 120.0, {}};
  auto session = Session::Create(info, o);
  std::vector<RepairedFrame> out;
  for (auto _ : state) {
    state.PauseTiming();
    (*session)->Reset();
    for (int f = 0; f < first; ++f) (void)(*session)->Push(motion.FrameAt(f), &out);
    auto job = (*session)->TakeWindowSolve();
    if (job) {
      job->Run();
      (*session)->AdoptWindowSolve(std::move(job));
    }
    for (int f = first; f < motion.frame_count(); ++f) (void)(*session)->Push(motion.FrameAt(f), &out);
    auto next = (*session)->TakeWindowSolve();
    if (!next) {
      state.SkipWithError("no second solve was due");
      break;
    }
    state.ResumeTiming();
    next->Run();
  }
}
BENCHMARK(BM_WindowSolveSliding)
    ->ArgNames({"markers", "window"})
    ->ArgsProduct({{20, 41, 80}, {240, 1200}})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace mend::streaming

BENCHMARK_MAIN();
