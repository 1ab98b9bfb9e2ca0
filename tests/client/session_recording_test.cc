// The streaming session on a real recording: the bundled 85_02 with a burst
// cut in (40% of the markers vanish together, 3 times), replayed frame by
// frame as mendd runs it, window solves adopted on schedule: its fit budget,
// and its fills' steps from frame to frame; and with the `long` cut, what the
// local method does where no local model can be fitted; with `short` and
// `flicker`, how a bridge weighs a span harder than the marker's history.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "client/motion_io.h"
#include "streaming/occlusion.h"
#include "streaming/session.h"
#include "streaming/session_timing.h"

namespace mend::client {
namespace {

using streaming::Motion;
using streaming::RepairedFrame;
using streaming::Session;
using streaming::SessionCounters;
using streaming::SessionOptions;
using streaming::StreamInfo;

// The bundled 85_02 as mend eval reads it (unlabelled channels dropped).
void ReadBundled(Motion* out) {
  auto read = ReadMotion(MEND_SOURCE_DIR "/data/85_02.c3d");
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  *out = std::move(*read);
  DropUnlabelledChannels(out);
}

// `truth` with a protocol's occlusions (seeded) cut in.
void CutInto(const Motion& truth, streaming::OcclusionProtocol protocol, uint64_t seed, Motion* cut) {
  *cut = truth;
  auto mask = streaming::CutOcclusions(truth.observed, truth.rate_hz, protocol, seed);
  ASSERT_TRUE(mask.ok()) << mask.status().ToString();
  cut->observed = *mask;
}

// The options mend eval and mendd derive from their timing: 10 s window,
// lookahead 250 ms.
void EvalOptions(double rate_hz, SessionOptions* out) {
  streaming::SessionTiming timing;
  timing.lookahead_ms = 250;
  auto options = streaming::SessionOptionsFromTiming(rate_hz, timing);
  ASSERT_TRUE(options.ok()) << options.status().ToString();
  *out = *options;
}

// What a fill misses on the cut marker-frames of `cut` (on average and at
// worst), and the share of them whose miss is within the error estimate
// published for them. Those it says are unrecoverable (a marker not seen
// yet: `edge`) are left out, as mend eval leaves them.
struct FillScore {
  int cut = 0;  // cut marker-frames scored
  double mean_mm = 0;
  double worst_mm = 0;
  double covered = 0;
};
FillScore Score(const Motion& truth, const Motion& cut, const streaming::StreamFillResult& filled) {
  FillScore s;
  int within = 0;
  for (int t = 0; t < cut.frame_count(); ++t)
    for (int m = 0; m < cut.marker_count(); ++m) {
      if (cut.observed(t, m) || !truth.observed(t, m)) continue;
      if (filled.states[size_t(t)][size_t(m)] == streaming::MarkerState::kUnrecoverable) continue;
      const double e = (filled.motion.position_mm.row(t).segment<3>(3 * m) -
                        truth.position_mm.row(t).segment<3>(3 * m)).norm();
      s.mean_mm += e;
      s.worst_mm = std::max(s.worst_mm, e);
      within += e <= filled.error_mm(t, m) ? 1 : 0;
      ++s.cut;
    }
  if (s.cut > 0) {
    s.mean_mm /= s.cut;
    s.covered = double(within) / s.cut;
  }
  return s;
}

// `protocol` (seed) cut into `truth`, filled with options `a` and `b`, and
// both fills scored.
void ScoreBoth(const Motion& truth, streaming::OcclusionProtocol protocol, uint64_t seed, const SessionOptions& a,
               const SessionOptions& b, FillScore* with_a, FillScore* with_b) {
  Motion cut;
  ASSERT_NO_FATAL_FAILURE(CutInto(truth, protocol, seed, &cut));
  auto fa = streaming::FillByStreaming(cut, a);
  auto fb = streaming::FillByStreaming(cut, b);
  ASSERT_TRUE(fa.ok() && fb.ok());
  *with_a = Score(truth, cut, *fa);
  *with_b = Score(truth, cut, *fb);
}

// A frame where no gap starts refits at most max_refits_per_frame local
// models (fits ahead for later gaps aside). In particular the markers of a
// burst, whose neighbours a solve adopted mid-gap ranks differently, keep
// their models until a frame has refit budget for them, instead of all
// refitting (and going to quick fits) on the frame the solve is adopted.
TEST(SessionOnRecording, FramesWithoutGapStartsKeepToTheRefitBudget) {
  Motion truth, cut;
  ASSERT_NO_FATAL_FAILURE(ReadBundled(&truth));
  ASSERT_NO_FATAL_FAILURE(CutInto(truth, streaming::OcclusionProtocol::kBurst, 1, &cut));
  SessionOptions o;
  o.window_frames = 240;
  o.lookahead_frames = 30;
  auto session = Session::Create(StreamInfo{"burst", "", cut.labels, cut.rate_hz, cut.skeleton}, o);
  ASSERT_TRUE(session.ok()) << session.status().ToString();
  const int markers = cut.marker_count();
  std::vector<RepairedFrame> out;
  SessionCounters before;
  int over_budget = 0, frames_checked = 0, solves_mid_burst = 0;
  for (int f = 0; f < cut.frame_count(); ++f) {
    out.clear();
    ASSERT_TRUE((*session)->Push(cut.FrameAt(f), &out).ok());
    const SessionCounters& c = (*session)->counters();
    for (const RepairedFrame& e : out) {
      const int t = static_cast<int>(e.input.sequence);
      int starts = 0, missing = 0;
      for (int m = 0; m < markers; ++m) {
        missing += !cut.observed(t, m);
        starts += t > 0 && cut.observed(t - 1, m) && !cut.observed(t, m);
      }
      const uint64_t fits = (c.local_fits - before.local_fits) - (c.fits_ahead - before.fits_ahead);
      if (c.solves_adopted != before.solves_adopted && missing > markers / 3) ++solves_mid_burst;
      if (starts == 0) {
        ++frames_checked;
        if (fits > static_cast<uint64_t>(o.max_refits_per_frame)) {
          ++over_budget;
          std::printf("frame %d: %llu fits, no gap starts, %d markers missing\n", t,
                      static_cast<unsigned long long>(fits), missing);
        }
      }
    }
    if (auto job = (*session)->TakeWindowSolve()) {
      job->Run();
      (*session)->AdoptWindowSolve(std::move(job));
    }
    before = (*session)->counters();
  }
  EXPECT_GT(solves_mid_burst, 0) << "the cut no longer has a solve adopted during a burst";
  EXPECT_GT(frames_checked, 700);
  EXPECT_EQ(over_budget, 0);
  EXPECT_EQ((*session)->counters().quick_fits, 0u);
}

// Session::Prepare between frames (as mendd calls it once a frame is out)
// makes the next frame's local fits ahead; that frame takes those the frames
// pushed meanwhile did not change and fits the others itself. Session::Warm
// (as mendd calls it shortly before the next frame is due) runs the next
// emission dry and puts back everything it changed. So every published value,
// state, error estimate and flag is the same to the bit as without them, with
// Prepare, Warm or both, at the 2 s window of the benchmarks and mendd's 10 s,
// on every protocol, with window solves adopted (Prepare adopts one due at the
// next Push ahead of it), and so are the counters (but
// `warms`); most fits of `long` and `burst` are taken. At lookahead 0 the next
// frame is not there yet: nothing prepared or warmed.
TEST(SessionOnRecording, PreparedFitsAndWarmsLeaveEveryOutputBitForBit) {
  Motion truth;
  ASSERT_NO_FATAL_FAILURE(ReadBundled(&truth));
  struct Run {
    std::vector<RepairedFrame> frames;
    SessionCounters counters;
    SessionCounters before_flush;  // after the last Push (and Prepare, Warm)
  };
  const auto replay = [](const Motion& cut, const SessionOptions& o, bool prepare, bool warm, Run* run) {
    auto session = Session::Create(StreamInfo{"prepare", "", cut.labels, cut.rate_hz, cut.skeleton}, o);
    ASSERT_TRUE(session.ok()) << session.status().ToString();
    std::vector<RepairedFrame> out;
    for (int f = 0; f < cut.frame_count(); ++f) {
      out.clear();
      ASSERT_TRUE((*session)->Push(cut.FrameAt(f), &out).ok());
      for (RepairedFrame& r : out) run->frames.push_back(std::move(r));
      if (auto job = (*session)->TakeWindowSolve()) {
        job->Run();
        (*session)->AdoptWindowSolve(std::move(job));
      }
      if (prepare) (*session)->Prepare();
      if (warm) (*session)->Warm();
    }
    run->before_flush = (*session)->counters();
    out.clear();
    (*session)->Flush(&out);
    for (RepairedFrame& r : out) run->frames.push_back(std::move(r));
    run->counters = (*session)->counters();
  };
  const auto same_frames = [](const Run& x, const Run& y) {
    if (x.frames.size() != y.frames.size()) return -1;
    int differ = 0;
    for (size_t i = 0; i < x.frames.size(); ++i) {
      const RepairedFrame& a = x.frames[i];
      const RepairedFrame& b = y.frames[i];
      const bool same = a.input.sequence == b.input.sequence && a.state == b.state &&
                        a.deadline_missed == b.deadline_missed &&
                        a.position_mm.size() == b.position_mm.size() && a.error_mm.size() == b.error_mm.size() &&
                        std::equal(a.position_mm.data(), a.position_mm.data() + a.position_mm.size(),
                                   b.position_mm.data()) &&
                        std::equal(a.error_mm.data(), a.error_mm.data() + a.error_mm.size(), b.error_mm.data());
      differ += same ? 0 : 1;
    }
    return differ;
  };
  // Every counter but `warms`, as one tuple.
  const auto counts = [](const SessionCounters& c) {
    return std::vector<uint64_t>{c.frames_in, c.frames_out, c.marker_observed, c.marker_filled,
                                 c.marker_predicted, c.marker_unrecoverable, c.invalid_values, c.local_fills,
                                 c.global_fills, c.hold_fills, c.rejected_fills, c.local_fits, c.quick_fits,
                                 c.fits_ahead, c.short_gap_fits, c.causal_gap_fits, c.prepared_fits,
                                 c.prepared_fits_taken, c.prepared_return_fits, c.prepared_return_fits_taken,
                                 c.local_backtests, c.local_backtests_prepared,
                                 c.refits_waited, c.longest_refit_wait,
                                 c.solves_prepared, c.solves_adopted, c.solves_late};
  };
  for (int window : {240, 1200}) {
    for (int lookahead : {30, 0}) {
      for (const auto protocol : streaming::AllOcclusionProtocols()) {
        const std::string name = std::string(streaming::OcclusionProtocolName(protocol)) + ", window " +
                                 std::to_string(window) + ", lookahead " + std::to_string(lookahead);
        Motion cut;
        ASSERT_NO_FATAL_FAILURE(CutInto(truth, protocol, 1, &cut));
        SessionOptions o;
        o.window_frames = window;
        o.lookahead_frames = lookahead;
        Run plain, prepared, warmed, both;
        ASSERT_NO_FATAL_FAILURE(replay(cut, o, false, false, &plain));
        ASSERT_NO_FATAL_FAILURE(replay(cut, o, true, false, &prepared));
        ASSERT_NO_FATAL_FAILURE(replay(cut, o, false, true, &warmed));
        ASSERT_NO_FATAL_FAILURE(replay(cut, o, true, true, &both));
        EXPECT_EQ(same_frames(plain, prepared), 0) << name << ", prepared";
        EXPECT_EQ(same_frames(plain, warmed), 0) << name << ", warmed";
        EXPECT_EQ(same_frames(plain, both), 0) << name << ", prepared and warmed";
        EXPECT_EQ(counts(warmed.counters), counts(plain.counters)) << name;
        EXPECT_EQ(counts(both.counters), counts(prepared.counters)) << name;
        const SessionCounters& p = prepared.counters;
        EXPECT_EQ(p.local_fits, plain.counters.local_fits) << name;
        EXPECT_EQ(p.quick_fits, plain.counters.quick_fits) << name;
        EXPECT_EQ(plain.counters.prepared_fits, 0u) << name;
        EXPECT_EQ(plain.counters.warms, 0u) << name;
        EXPECT_EQ(plain.counters.prepared_return_fits, 0u) << name;
        EXPECT_LE(p.prepared_fits_taken, p.prepared_fits) << name;
        EXPECT_LE(p.prepared_return_fits_taken, p.prepared_return_fits) << name;
        EXPECT_EQ(plain.counters.local_backtests_prepared, 0u) << name;
        EXPECT_EQ(p.local_backtests, plain.counters.local_backtests) << name;
        if (lookahead == 0) {
          EXPECT_EQ(p.prepared_fits, 0u) << name;
          EXPECT_EQ(p.prepared_return_fits, 0u) << name;
          EXPECT_EQ(both.counters.warms, 0u) << name;
        } else {
          // Every frame but the first L + 1 and the last (no frame follows it).
          EXPECT_GE(both.counters.warms, static_cast<uint64_t>(cut.frame_count() - lookahead - 2)) << name;
          if (protocol == streaming::OcclusionProtocol::kLong || protocol == streaming::OcclusionProtocol::kBurst) {
            EXPECT_GT(p.prepared_fits_taken, p.local_fits / 2) << name;
          } else {
            EXPECT_GT(p.prepared_fits_taken, 0u) << name;
          }
          // A fit the newest frame adds a training frame to (a marker back
          // after its gap) is Prepare's with that frame added, not made again:
          // the fits not taken are those planned otherwise once the newest
          // frame is here (the return it brings changes the gap's
          // neighbours). Before, flicker's taken 53% of its prepared fits,
          // short's 34%, burst's 80% (window 240).
          const double share = protocol == streaming::OcclusionProtocol::kShort  ? 0.6
                               : protocol == streaming::OcclusionProtocol::kEdge ? 0.0
                                                                                  : 0.95;
          EXPECT_GE(static_cast<double>(p.prepared_fits_taken), share * static_cast<double>(p.prepared_fits))
              << name << ": " << p.prepared_fits_taken << " of " << p.prepared_fits;
          // short's gaps are as long as the lookahead (0.25 s): each returns
          // with the frame that emits its start, whose fit Prepare makes too
          // (SessionCounters::prepared_return_fits). Without those, 20 of
          // short's 67 fits were made on the frame's path; with them 5, on
          // the frames where a window solve was adopted (ranking other
          // neighbours than Prepare saw). Prepare now adopts a solve due at
          // the next Push itself, so no emission of a pushed frame fits on its
          // own: every fit is Prepare's, or one ahead (made by Prepare too).
          // Flush, with no Prepare before its emissions, is left out.
          const SessionCounters& q = prepared.before_flush;
          const uint64_t own = q.local_fits - q.prepared_fits_taken - q.prepared_return_fits_taken - q.fits_ahead;
          if (protocol == streaming::OcclusionProtocol::kShort) {
            EXPECT_GT(p.prepared_return_fits_taken, 0u) << name;
          }
          EXPECT_EQ(own, 0u) << name << ": " << own << " of " << q.local_fits;
          // The backtests of the bridges an emission decides run on terms
          // Prepare made (LocalBacktestTermsOf), where it knew the gap's
          // return: flicker's 1-10 frame gaps (471 of 492), short's
          // returning on the frame pushed next (15 of 22); not burst's or
          // long's, seen to return first on the newest frame mid-gap.
          if (protocol == streaming::OcclusionProtocol::kFlicker ||
              protocol == streaming::OcclusionProtocol::kShort) {
            EXPECT_GE(3 * p.local_backtests_prepared, 2 * p.local_backtests)
                << name << ": " << p.local_backtests_prepared << " of " << p.local_backtests;
          }
        }
      }
    }
  }
}

// No fill of the local method (the default) steps farther from the value
// published the frame before than a marker on a body moves in a frame (20 m/s,
// plus 50 mm), over 8 seeds of the burst at mend eval's timing; with the global
// method the guard against such steps fires. Where two bursts overlap, 29 of
// the 41 markers are gone for a few frames, a whole leg with them, and the
// global model is aligned on a dozen markers of the upper body. When it was the
// local method's fallback, the engine stepped by 271 mm in one frame on seed 7
// and, with a change to the local fits tried and not kept (every other frame
// read), by 1.45 m on seed 2 (the global model's value under the floor), the
// offset carried from it keeping the shin 2.7 m off for half a second. The
// local method no longer falls back to it. The global method's fills that step
// so far are carried with the neighbours instead (rejected_fills), yet it still
// steps by up to 465 mm on these cuts (seed 4): not asserted here, not yet
// understood.
TEST(SessionOnRecording, FillsNeverStepFartherThanABodyMovesInAFrame) {
  Motion truth;
  ASSERT_NO_FATAL_FAILURE(ReadBundled(&truth));
  const double step_mm = 50.0 + 20000.0 / truth.rate_hz;
  for (const auto method : {streaming::SessionMethod::kLocal, streaming::SessionMethod::kGlobal}) {
    uint64_t rejected = 0;
    for (uint64_t seed = 1; seed <= 8; ++seed) {
      Motion cut;
      ASSERT_NO_FATAL_FAILURE(CutInto(truth, streaming::OcclusionProtocol::kBurst, seed, &cut));
      SessionOptions options;
      ASSERT_NO_FATAL_FAILURE(EvalOptions(cut.rate_hz, &options));
      options.method = method;
      auto session = Session::Create(StreamInfo{"burst", "", cut.labels, cut.rate_hz, cut.skeleton}, options);
      ASSERT_TRUE(session.ok()) << session.status().ToString();
      std::vector<RepairedFrame> out, all;
      for (int f = 0; f < cut.frame_count(); ++f) {
        out.clear();
        ASSERT_TRUE((*session)->Push(cut.FrameAt(f), &out).ok());
        if (auto job = (*session)->TakeWindowSolve()) {
          job->Run();
          (*session)->AdoptWindowSolve(std::move(job));
        }
        for (RepairedFrame& e : out) all.push_back(std::move(e));
      }
      out.clear();
      (*session)->Flush(&out);
      for (RepairedFrame& e : out) all.push_back(std::move(e));
      ASSERT_EQ(static_cast<int>(all.size()), cut.frame_count());
      double worst_step = 0, worst_error = 0;
      for (int t = 1; t < cut.frame_count(); ++t)
        for (int m = 0; m < cut.marker_count(); ++m) {
          if (cut.observed(t, m)) continue;
          worst_step = std::max(worst_step, (all[t].position_mm.segment<3>(3 * m) -
                                             all[t - 1].position_mm.segment<3>(3 * m)).norm());
          if (truth.observed(t, m))
            worst_error = std::max(worst_error, (all[t].position_mm.segment<3>(3 * m) -
                                                 truth.position_mm.row(t).segment<3>(3 * m).transpose()).norm());
        }
      if (method == streaming::SessionMethod::kLocal) {
        EXPECT_LE(worst_step, step_mm) << "seed " << seed;
        EXPECT_LT(worst_error, 1500.0) << "seed " << seed;
      }
      rejected += (*session)->counters().rejected_fills;
    }
    if (method == streaming::SessionMethod::kGlobal) {
      EXPECT_GT(rejected, 0u);
    }
  }
}

// Where no local model can be fitted for a missing marker (in 85_02 `long`,
// about a fifth of the cut marker-frames: its ranked neighbours were seen with
// it on too few frames of the window, or too few are left), the local method
// carries it with its nearest markers. It does not fall back to the global
// low-rank model: aligned on what is visible of a turning body, that model
// missed this cut (seed 2) by 44 mm on average and by up to 560 mm, against
// 21 and 106 mm carried.
TEST(SessionOnRecording, WithoutALocalModelAMarkerIsCarriedNotTakenFromTheGlobalModel) {
  Motion truth, cut;
  ASSERT_NO_FATAL_FAILURE(ReadBundled(&truth));
  ASSERT_NO_FATAL_FAILURE(CutInto(truth, streaming::OcclusionProtocol::kLong, 2, &cut));
  SessionOptions options;
  ASSERT_NO_FATAL_FAILURE(EvalOptions(cut.rate_hz, &options));
  ASSERT_EQ(options.method, streaming::SessionMethod::kLocal);
  auto filled = streaming::FillByStreaming(cut, options);
  ASSERT_TRUE(filled.ok()) << filled.status().ToString();
  EXPECT_EQ(filled->counters.global_fills, 0u);
  EXPECT_GT(filled->counters.hold_fills, 0u);
  EXPECT_GT(filled->counters.local_fills, filled->counters.hold_fills);
  const FillScore score = Score(truth, cut, *filled);
  ASSERT_GT(score.cut, 0);
  EXPECT_LT(score.mean_mm, 30.0);
  EXPECT_LT(score.worst_mm, 250.0);
}

// A bridge's model-guided part is weighed, and its error estimated, by a
// backtest on the marker's own history. In the jumps and the twist of 85_02
// the 0.25 s gaps of `short` fall where the body moves faster than in most of
// that history, and the backtest understated the bridge's miss: a third of
// the fills were off by more than their estimate. The neighbours' plain
// interpolation over the gap's own span says how much harder it is, and the
// model's backtested miss is scaled by that too (SessionOptions::
// bridge_span_difficulty); where the return is the newest frame, as it is for
// these gaps when the lookahead first sees it, that span was not measured at
// all before. The fills stay what they were (both misses scale alike), the
// estimates cover four fills in five, and on `flicker`, whose returns the
// lookahead sees earlier, the fusion leans less on the model where the span
// is hard, and misses less.
TEST(SessionOnRecording, BridgeEstimatesHoldWhereTheSpanIsHarderThanTheMarkersHistory) {
  Motion truth;
  ASSERT_NO_FATAL_FAILURE(ReadBundled(&truth));
  SessionOptions on;
  ASSERT_NO_FATAL_FAILURE(EvalOptions(truth.rate_hz, &on));
  ASSERT_TRUE(on.bridge_span_difficulty);
  // The two-way fusion of model and plain interpolation, whose balance the
  // scaling keeps; the rigid carry of a long span (bridge_carry_frames) is
  // scaled too, and shifts that balance where it takes part.
  on.bridge_carry_frames = 0;
  SessionOptions off = on;
  off.bridge_span_difficulty = false;
  for (uint64_t seed : {1, 2, 3}) {
    FillScore with, without;
    ASSERT_NO_FATAL_FAILURE(ScoreBoth(truth, streaming::OcclusionProtocol::kShort, seed, on, off, &with, &without));
    EXPECT_NEAR(with.mean_mm, without.mean_mm, 0.01 * without.mean_mm) << "short, seed " << seed;
    EXPECT_GE(with.covered, 0.8) << "short, seed " << seed;
    EXPECT_LT(without.covered, 0.75) << "short, seed " << seed;  // what it was

    ASSERT_NO_FATAL_FAILURE(ScoreBoth(truth, streaming::OcclusionProtocol::kFlicker, seed, on, off, &with, &without));
    EXPECT_LT(with.mean_mm, 0.97 * without.mean_mm) << "flicker, seed " << seed;
  }
}

// A local fit weighs its training frames by how near their pose is to the
// current one. Where the window holds enough frames near it (their
// effective count, pose_min_effective_frames), the kernel is narrower
// (pose_bandwidth_narrow): the markers `edge` predicts to the end of 85_02
// then follow fits of the poses they are in, and miss 4-10% less than with
// the broad kernel alone. Both kernels are used on this recording: the rule
// with an unreachable count is the broad kernel to the bit, with a count of
// 0 the narrow one, and the default is neither.
TEST(SessionOnRecording, FitsAreMoreLocalInPoseWhereTheWindowHoldsEnoughFramesNearIt) {
  Motion truth;
  ASSERT_NO_FATAL_FAILURE(ReadBundled(&truth));
  SessionOptions on;
  ASSERT_NO_FATAL_FAILURE(EvalOptions(truth.rate_hz, &on));
  ASSERT_GT(on.pose_bandwidth_narrow, 0);
  ASSERT_LT(on.pose_bandwidth_narrow, on.pose_bandwidth);
  SessionOptions broad = on;
  broad.pose_bandwidth_narrow = 0;
  for (uint64_t seed : {1, 2, 3}) {
    FillScore with, without;
    ASSERT_NO_FATAL_FAILURE(ScoreBoth(truth, streaming::OcclusionProtocol::kEdge, seed, on, broad, &with, &without));
    ASSERT_GT(with.cut, 0);
    EXPECT_LT(with.mean_mm, 0.975 * without.mean_mm) << "edge, seed " << seed;
  }
  Motion cut;
  ASSERT_NO_FATAL_FAILURE(CutInto(truth, streaming::OcclusionProtocol::kEdge, 1, &cut));
  SessionOptions never = on, always = on, narrow_only = on;
  never.pose_min_effective_frames = 1e9;
  always.pose_min_effective_frames = 0;
  narrow_only.pose_bandwidth = on.pose_bandwidth_narrow;
  narrow_only.pose_bandwidth_narrow = 0;
  auto fill = [&](const SessionOptions& o) {
    auto filled = streaming::FillByStreaming(cut, o);
    EXPECT_TRUE(filled.ok()) << filled.status().ToString();
    return filled.ok() ? filled->motion.position_mm : Eigen::MatrixXd();
  };
  const Eigen::MatrixXd by_default = fill(on);
  EXPECT_TRUE(fill(never) == fill(broad)) << "an unreachable count keeps the broad kernel";
  EXPECT_TRUE(fill(always) == fill(narrow_only)) << "a count of 0 takes the narrow kernel";
  EXPECT_FALSE(by_default == fill(broad));
  EXPECT_FALSE(by_default == fill(always));
}

// With a lookahead of 10 s (mend fill --method stream, or mendd's longest
// windows) a 2 s gap of `long` is bridged from its first frame, and where
// gaps of one marker run together it is gone for most of the window: its
// local model is fitted on the few poses at the ends of the gap, plain
// interpolation runs straight through the walking body, and the fusion of
// the two missed one marker of seed 2 by 696 mm on average. The rigid carry
// of long spans (bridge_carry_frames) takes part in the fusion there.
TEST(SessionOnRecording, LongBridgesOfAMarkerGoneForMostOfTheWindowMoveWithItsNearestMarkers) {
  Motion truth;
  ASSERT_NO_FATAL_FAILURE(ReadBundled(&truth));
  streaming::SessionTiming timing;
  timing.lookahead_ms = 10000;
  auto derived = streaming::SessionOptionsFromTiming(truth.rate_hz, timing);
  ASSERT_TRUE(derived.ok()) << derived.status().ToString();
  SessionOptions on = *derived;
  ASSERT_GT(on.bridge_carry_frames, 0);
  SessionOptions off = on;
  off.bridge_carry_frames = 0;
  double sum_on = 0, sum_off = 0;
  for (uint64_t seed : {1, 2, 3}) {
    FillScore with, without;
    ASSERT_NO_FATAL_FAILURE(ScoreBoth(truth, streaming::OcclusionProtocol::kLong, seed, on, off, &with, &without));
    EXPECT_LT(with.mean_mm, 1.05 * without.mean_mm) << "seed " << seed;
    EXPECT_LT(with.worst_mm, 500.0) << "seed " << seed;
    sum_on += with.mean_mm;
    sum_off += without.mean_mm;
  }
  EXPECT_LT(sum_on, 0.5 * sum_off);  // 17.8 against 68.6 mm on average
}

}  // namespace
}  // namespace mend::client
