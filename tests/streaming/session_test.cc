#include "streaming/session.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <cmath>
#include <limits>
#include <random>

#include "streaming/occlusion.h"
#include "streaming/session_timing.h"

namespace mend::streaming {
namespace {

// A synthetic body: `segments` rigid segments of 4 markers each, every segment
// rotating about its own axis and the whole body travelling and turning. A
// marker on a segment is an exact rigid function of its segment mates.
Motion RigidBodies(int frames, int segments, double rate_hz, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 60.0);
  Motion motion;
  motion.rate_hz = rate_hz;
  const int markers = 4 * segments;
  motion.labels.resize(markers);
  for (int m = 0; m < markers; ++m) motion.labels[m] = "M" + std::to_string(m);
  motion.Resize(frames, markers);
  std::vector<Eigen::Vector3d> local(markers);
  std::vector<Eigen::Vector3d> centre(segments), axis(segments);
  for (int s = 0; s < segments; ++s) {
    centre[s] = Eigen::Vector3d(n(rng) * 4, n(rng) * 4, 900 + n(rng) * 4);
    axis[s] = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    for (int k = 0; k < 4; ++k) local[4 * s + k] = Eigen::Vector3d(n(rng), n(rng), n(rng));
  }
  for (int f = 0; f < frames; ++f) {
    const double time = f / rate_hz;
    const Eigen::Matrix3d body =
        Eigen::AngleAxisd(0.8 * time, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d travel(600.0 * time, 200.0 * std::sin(time), 0.0);
    for (int s = 0; s < segments; ++s) {
      const Eigen::Matrix3d seg =
          Eigen::AngleAxisd(0.9 * std::sin(2.0 * time + s), axis[s]).toRotationMatrix();
      for (int k = 0; k < 4; ++k) {
        const int m = 4 * s + k;
        const Eigen::Vector3d p = body * (centre[s] + seg * local[m]) + travel;
        motion.position_mm.block<1, 3>(f, 3 * m) = p.transpose();
        motion.observed(f, m) = true;
      }
    }
  }
  return motion;
}

SessionOptions Options(int lookahead) {
  SessionOptions o;
  o.lookahead_frames = lookahead;
  o.window_frames = 240;
  return o;
}

// `truth` (6 segments) with one marker of each segment, 4 s + 1, missing on
// frames 300-419: 6 markers vanishing together.
Motion OneMarkerPerSegmentGone(const Motion& truth) {
  Motion input = truth;
  for (int f = 300; f < 420; ++f)
    for (int s = 0; s < 6; ++s) input.observed(f, 4 * s + 1) = false;
  return input;
}

double MaxError(const Motion& truth, const Motion& filled, int marker, int from, int to) {
  double worst = 0;
  for (int f = from; f < to; ++f)
    worst = std::max(worst, (filled.position_mm.block<1, 3>(f, 3 * marker) -
                             truth.position_mm.block<1, 3>(f, 3 * marker)).norm());
  return worst;
}

TEST(Session, PublishesEveryFrameInOrderAfterLookahead) {
  Motion motion = RigidBodies(100, 3, 120.0, 1);
  auto session = Session::Create(StreamInfo{"s", "", motion.labels, 120.0, {}}, Options(5));
  ASSERT_TRUE(session.ok()) << session.status().ToString();
  std::vector<RepairedFrame> out;
  for (int f = 0; f < 5; ++f) ASSERT_TRUE((*session)->Push(motion.FrameAt(f), &out).ok());
  EXPECT_TRUE(out.empty()) << "frame 0 must wait for frame 5";
  ASSERT_TRUE((*session)->Push(motion.FrameAt(5), &out).ok());
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].input.sequence, 0u);
  for (int f = 6; f < 100; ++f) ASSERT_TRUE((*session)->Push(motion.FrameAt(f), &out).ok());
  (*session)->Flush(&out);
  ASSERT_EQ(out.size(), 100u);
  for (int f = 0; f < 100; ++f) EXPECT_EQ(out[f].input.sequence, static_cast<uint64_t>(f));
  EXPECT_EQ((*session)->counters().frames_out, 100u);
}

TEST(Session, ObservedValuesPassThroughBitForBit) {
  Motion motion = RigidBodies(300, 3, 120.0, 2);
  for (int f = 100; f < 200; ++f) motion.observed(f, 5) = false;
  auto filled = FillByStreaming(motion, Options(10));
  ASSERT_TRUE(filled.ok());
  for (int f = 0; f < 300; ++f)
    for (int m = 0; m < 12; ++m) {
      if (!motion.observed(f, m)) continue;
      for (int k = 0; k < 3; ++k) {
        ASSERT_EQ(filled->motion.position_mm(f, 3 * m + k), motion.position_mm(f, 3 * m + k));
      }
    }
}

TEST(Session, LocalModelRecoversMarkerOnRigidSegmentExactly) {
  Motion truth = RigidBodies(600, 4, 120.0, 3);
  Motion input = truth;
  for (int f = 200; f < 440; ++f) input.observed(f, 6) = false;  // 2 s gap
  for (int lookahead : {0, 30}) {
    // With exactly the three segment mates as neighbours the model is exact.
    SessionOptions exact = Options(lookahead);
    exact.neighbours = 3;
    auto filled = FillByStreaming(input, exact);
    ASSERT_TRUE(filled.ok());
    // Causal: the model alone, exact. With lookahead the bridge fuses in plain
    // interpolation by its backtested miss, which costs a fraction of a mm.
    EXPECT_LT(MaxError(truth, filled->motion, 6, 200, 440), lookahead == 0 ? 1e-2 : 0.5) << "lookahead " << lookahead;
    EXPECT_GT(filled->counters.local_fills, 0u);
    // With the default (more, partly non-rigid, neighbours) it stays within a
    // few mm. Which three non-rigid markers join the mates is arbitrary here:
    // these segments are not joined, so the proximity term of the ranking
    // says nothing about them (sub-millimetre by std alone, 4.1 mm with it).
    auto wide = FillByStreaming(input, Options(lookahead));
    ASSERT_TRUE(wide.ok());
    EXPECT_LT(MaxError(truth, wide->motion, 6, 200, 440), 5.0) << "lookahead " << lookahead;
  }
}

// A window longer than 480 frames is read in full only within 120 frames of
// the frame being filled and sampled farther out. Here marker 6's rigid mate 5
// is missing from 850 to 1010 and marker 6 itself from 1000 on, so when mate 5
// returns and the model of the three mates is fitted (frame 1010), every frame
// where all four were seen lies more than 120 frames back: the fit must come
// from the sampled far part. Once the offset carried from the earlier model's
// fill has faded (offset_decay_frames) the fill is exact; without the far
// part it stays tens of mm off.
TEST(Session, SampledFarWindowStillTeachesTheLocalModel) {
  Motion truth = RigidBodies(1500, 4, 120.0, 5);
  Motion input = truth;
  for (int f = 850; f < 1010; ++f) input.observed(f, 5) = false;
  for (int f = 1000; f < 1300; ++f) input.observed(f, 6) = false;
  SessionOptions o = Options(0);
  o.window_frames = 1200;
  o.neighbours = 3;
  auto filled = FillByStreaming(input, o);
  ASSERT_TRUE(filled.ok());
  EXPECT_LT(MaxError(truth, filled->motion, 6, 1200, 1300), 1e-2);
  EXPECT_EQ(filled->counters.hold_fills, 0u);
}

TEST(Session, StatesSayFilledWhenTheReturnIsInTheLookahead) {
  Motion truth = RigidBodies(400, 3, 120.0, 4);
  Motion input = truth;
  for (int f = 100; f < 160; ++f) input.observed(f, 2) = false;
  auto filled = FillByStreaming(input, Options(20));
  ASSERT_TRUE(filled.ok());
  EXPECT_EQ(filled->states[120][2], MarkerState::kPredicted);  // return at 160 is 40 frames away
  EXPECT_EQ(filled->states[150][2], MarkerState::kFilled);
  EXPECT_EQ(filled->states[99][2], MarkerState::kObserved);
  EXPECT_GT(filled->error_mm(150, 2), 0.0f);
}

TEST(Session, GapEndMeetsObservedTrajectoryWithoutJump) {
  Motion truth = RigidBodies(400, 3, 120.0, 5);
  // Soft tissue: marker 1 drifts 30 mm off its segment during the gap, so the
  // model alone would land 30 mm off where the marker reappears.
  Motion input = truth;
  for (int f = 100; f < 400; ++f) truth.position_mm(f, 3 * 1) += 30.0 * std::min(1.0, (f - 100) / 80.0);
  input.position_mm = truth.position_mm;
  for (int f = 100; f < 180; ++f) input.observed(f, 1) = false;
  auto filled = FillByStreaming(input, Options(30));
  ASSERT_TRUE(filled.ok());
  const Eigen::Vector3d last_fill = filled->motion.position_mm.block<1, 3>(179, 3).transpose();
  const Eigen::Vector3d back = truth.position_mm.block<1, 3>(180, 3).transpose();
  const Eigen::Vector3d step_true = back - truth.position_mm.block<1, 3>(179, 3).transpose();
  EXPECT_LT((back - last_fill - step_true).norm(), 2.0);
}

// A gap of at most bridge_without_fit_frames frames whose return the
// lookahead sees fits no local model; a longer one does. Both are filled to
// within a millimetre on rigid segments (the short one carried with its
// segment and interpolated to the return). With the option at 0 the short
// gap fits a model too.
TEST(Session, GapsOfAFewFramesSeenEndToEndFitNoModel) {
  Motion truth = RigidBodies(600, 4, 120.0, 12);
  Motion input = truth;
  for (int f = 300; f < 302; ++f) input.observed(f, 1) = false;  // 2 frames
  for (int f = 400; f < 403; ++f) input.observed(f, 5) = false;  // 3 frames
  SessionOptions o = Options(30);
  ASSERT_EQ(o.bridge_without_fit_frames, 2);
  auto filled = FillByStreaming(input, o);
  ASSERT_TRUE(filled.ok()) << filled.status().ToString();
  EXPECT_EQ(filled->counters.local_fits, 1u) << "the 3-frame gap only";
  EXPECT_LT(MaxError(truth, filled->motion, 1, 300, 302), 1.0);
  EXPECT_LT(MaxError(truth, filled->motion, 5, 400, 403), 1.0);
  o.bridge_without_fit_frames = 0;
  auto every = FillByStreaming(input, o);
  ASSERT_TRUE(every.ok()) << every.status().ToString();
  EXPECT_EQ(every->counters.local_fits, 2u);
}

// A gap of at most short_gap_fit_frames whose return the lookahead sees fits
// its model on the frames near it only (counted short_gap_fits), keeps it for
// the gap (no refit in full later), and fills as closely as a full fit; a
// longer gap fits on the whole window.
TEST(Session, ShortGapsSeenEndToEndFitOnTheFramesNearThem) {
  Motion truth = RigidBodies(600, 4, 120.0, 12);
  Motion input = truth;
  for (int f = 200; f < 203; ++f) input.observed(f, 1) = false;  // 3 frames
  for (int f = 300; f < 310; ++f) input.observed(f, 5) = false;  // 10 frames
  for (int f = 400; f < 411; ++f) input.observed(f, 9) = false;  // 11 frames
  SessionOptions o = Options(30);
  ASSERT_EQ(o.short_gap_fit_frames, 10);
  ASSERT_EQ(o.refit_interval_frames, 10);
  auto filled = FillByStreaming(input, o);
  ASSERT_TRUE(filled.ok()) << filled.status().ToString();
  EXPECT_EQ(filled->counters.local_fits, 3u) << "one fit per gap, none refitted";
  EXPECT_EQ(filled->counters.short_gap_fits, 2u) << "the 3- and 10-frame gaps";
  EXPECT_EQ(filled->counters.quick_fits, 0u);
  EXPECT_LT(MaxError(truth, filled->motion, 1, 200, 203), 1.0);
  EXPECT_LT(MaxError(truth, filled->motion, 5, 300, 310), 1.0);
  EXPECT_LT(MaxError(truth, filled->motion, 9, 400, 411), 1.0);
  o.short_gap_fit_frames = 0;
  auto full = FillByStreaming(input, o);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  EXPECT_EQ(full->counters.local_fits, 3u);
  EXPECT_EQ(full->counters.short_gap_fits, 0u);
  EXPECT_LT(MaxError(truth, full->motion, 5, 300, 310), 1.0);
}

// A gap whose return the lookahead does not see (predicted; at lookahead 0
// every gap) fits on the causal_gap_fit_frames frames before it only while it
// is younger than the refit interval (counted causal_gap_fits), and on the
// whole window from its first periodic refit on: a 5-frame gap fits once, a
// 30-frame one 3 times (at its start and 10 and 20 frames on). Both are
// filled to within a millimetre on rigid segments. With the option at 0 the
// same fits read the whole window.
TEST(Session, PredictedGapsFitFirstOnTheFramesBeforeThem) {
  Motion truth = RigidBodies(600, 4, 120.0, 12);
  Motion input = truth;
  for (int f = 200; f < 205; ++f) input.observed(f, 1) = false;  // 5 frames
  for (int f = 300; f < 330; ++f) input.observed(f, 5) = false;  // 30 frames
  SessionOptions o = Options(0);
  ASSERT_EQ(o.causal_gap_fit_frames, 120);
  ASSERT_EQ(o.refit_interval_frames, 10);
  auto filled = FillByStreaming(input, o);
  ASSERT_TRUE(filled.ok()) << filled.status().ToString();
  EXPECT_EQ(filled->counters.local_fits, 4u);
  EXPECT_EQ(filled->counters.causal_gap_fits, 2u) << "each gap's first fit";
  EXPECT_EQ(filled->counters.short_gap_fits, 0u);
  EXPECT_EQ(filled->counters.quick_fits, 0u);
  EXPECT_EQ(filled->states[202][1], MarkerState::kPredicted);
  EXPECT_LT(MaxError(truth, filled->motion, 1, 200, 205), 1.0);
  EXPECT_LT(MaxError(truth, filled->motion, 5, 300, 330), 1.0);
  o.causal_gap_fit_frames = 0;
  auto full = FillByStreaming(input, o);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  EXPECT_EQ(full->counters.local_fits, 4u);
  EXPECT_EQ(full->counters.causal_gap_fits, 0u);
  EXPECT_LT(MaxError(truth, full->motion, 5, 300, 330), 1.0);
}

// Within a predicted gap's first refit interval its refits read the frames
// before it too: here marker 6, a neighbour of marker 5's model (the same
// rigid segment), vanishes 3 frames into 5's gap, and 5 refits at once. Fits:
// marker 5 at 300 and 303 (young, on the frames before) and its periodic
// refits at 313 and 323 (the whole window); marker 6 at 303 (young), 313 and
// 323. With the option at 0 the same 7 fits read the whole window.
TEST(Session, AYoungPredictedGapsRefitForANeighbourGoneReadsTheFramesBeforeIt) {
  Motion truth = RigidBodies(600, 4, 120.0, 12);
  Motion input = truth;
  for (int f = 300; f < 330; ++f) input.observed(f, 5) = false;
  for (int f = 303; f < 330; ++f) input.observed(f, 6) = false;
  SessionOptions o = Options(0);
  auto filled = FillByStreaming(input, o);
  ASSERT_TRUE(filled.ok()) << filled.status().ToString();
  EXPECT_EQ(filled->counters.local_fits, 7u);
  EXPECT_EQ(filled->counters.causal_gap_fits, 3u) << "5 at 300 and 303, 6 at 303";
  EXPECT_EQ(filled->counters.quick_fits, 0u);
  o.causal_gap_fit_frames = 0;
  auto full = FillByStreaming(input, o);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  EXPECT_EQ(full->counters.causal_gap_fits, 0u);
  EXPECT_EQ(full->counters.local_fits, 7u);
  // With two of its four markers gone the segment's rotation is only
  // partly seen (errors of 10-26 mm), and the fits on the frames before the
  // gaps miss no more than those on the whole window (measured: 2.4 and 3.3
  // mm over the young frames against 3.9 and 10.0).
  EXPECT_LE(MaxError(truth, filled->motion, 5, 300, 313), MaxError(truth, full->motion, 5, 300, 313));
  EXPECT_LE(MaxError(truth, filled->motion, 6, 303, 313), MaxError(truth, full->motion, 6, 303, 313));
  EXPECT_LE(MaxError(truth, filled->motion, 5, 300, 330), MaxError(truth, full->motion, 5, 300, 330));
  EXPECT_LE(MaxError(truth, filled->motion, 6, 303, 330), MaxError(truth, full->motion, 6, 303, 330));
}

// A marker with no model is carried with the rigid motion of its
// carry_neighbours nearest markers. Here its own segment (markers 1-3, within
// 40 mm of it) stands still while the next segment (markers 4-9, 100-160 mm
// away) swings about a joint at the origin: carried with its 3 nearest it
// stays put; with 6, half of them on the swinging segment, it is dragged
// along (the default, 4, takes one marker of the next segment: what that
// costs depends on the motion; docs/accuracy-rounds.md). Both carries are checked:
// within a gap before any model exists, and back from the lookahead's first
// sight of a marker not seen yet.
TEST(Session, MarkerWithoutAModelIsCarriedWithItsNearestMarkers) {
  Motion truth;
  truth.rate_hz = 120.0;
  truth.labels.resize(10);
  for (int m = 0; m < 10; ++m) truth.labels[m] = "M" + std::to_string(m);
  truth.Resize(120, 10);
  const Eigen::Vector3d own[4] = {{0, 0, 0}, {30, 0, 0}, {0, 30, 10}, {10, 10, 35}};
  for (int f = 0; f < 120; ++f) {
    const Eigen::Matrix3d swing =
        Eigen::AngleAxisd(3.0 * f / truth.rate_hz, Eigen::Vector3d::UnitY()).toRotationMatrix();
    for (int k = 0; k < 10; ++k) {
      const Eigen::Vector3d p = k < 4 ? own[k]
                                      : Eigen::Vector3d(swing * Eigen::Vector3d(100.0 + 10 * k, 5.0 * k, 20.0));
      truth.position_mm.block<1, 3>(f, 3 * k) = p.transpose();
      truth.observed(f, k) = true;
    }
  }
  Motion input = truth;
  for (int f = 5; f < 25; ++f) input.observed(f, 0) = false;  // a gap before the first model
  SessionOptions o = Options(0);
  ASSERT_EQ(o.carry_neighbours, 4);
  auto error_with = [&](const Motion& in, int carry, int from, int to) {
    o.carry_neighbours = carry;
    auto filled = FillByStreaming(in, o);
    EXPECT_TRUE(filled.ok()) << filled.status().ToString();
    if (!filled.ok()) return 1e9;
    EXPECT_EQ(filled->counters.local_fills, 0u);
    EXPECT_GT(filled->counters.hold_fills, 0u);
    return MaxError(truth, filled->motion, 0, from, to);
  };
  EXPECT_LT(error_with(input, 3, 5, 25), 1e-6);
  EXPECT_GT(error_with(input, 6, 5, 25), 5.0);

  Motion unseen = truth;  // first seen at frame 40; the lookahead (30) sees it from frame 10
  for (int f = 0; f < 40; ++f) unseen.observed(f, 0) = false;
  o = Options(30);
  EXPECT_LT(error_with(unseen, 3, 10, 40), 1e-6);
  EXPECT_GT(error_with(unseen, 6, 10, 40), 5.0);
  o.carry_neighbours = 0;
  EXPECT_NE(o.Validate().message().find("carry_neighbours"), std::string::npos);
  o.carry_neighbours = 17;  // the carry's points are held on the stack
  EXPECT_NE(o.Validate().message().find("carry_neighbours"), std::string::npos);
  o.carry_neighbours = 16;
  EXPECT_TRUE(o.Validate().ok());
}

// A marker not seen yet is carried back from its first sight with the
// nearest markers usable in both frames. The session keeps the nearest ones
// at the first sight (a prefix of 16); where fewer than carry_neighbours of
// them are usable in a frame, the other markers are scanned. Here one rigid
// body of 30 markers travels and turns, marker 0 is first seen at frame 40,
// and on every other frame before it its 20 nearest markers are gone: the
// carry with the far ones is still exact.
TEST(Session, AMarkerNotYetSeenIsCarriedWithFartherMarkersWhereItsNearestAreGone) {
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> u(-300.0, 300.0);
  Motion truth;
  truth.rate_hz = 120.0;
  const int markers = 30;
  truth.labels.resize(markers);
  for (int m = 0; m < markers; ++m) truth.labels[m] = "M" + std::to_string(m);
  truth.Resize(80, markers);
  std::vector<Eigen::Vector3d> local(markers, Eigen::Vector3d::Zero());
  for (int m = 1; m < markers; ++m) local[m] = Eigen::Vector3d(u(rng), u(rng), u(rng));
  for (int f = 0; f < 80; ++f) {
    const double time = f / truth.rate_hz;
    const Eigen::Matrix3d turn = Eigen::AngleAxisd(1.5 * time, Eigen::Vector3d(0.3, 0.2, 1.0).normalized()).toRotationMatrix();
    const Eigen::Vector3d travel(900.0 * time, 300.0 * time, 1000.0);
    for (int m = 0; m < markers; ++m) {
      truth.position_mm.block<1, 3>(f, 3 * m) = (turn * local[m] + travel).transpose();
      truth.observed(f, m) = true;
    }
  }
  std::vector<int> by_distance(markers - 1);
  for (int m = 1; m < markers; ++m) by_distance[m - 1] = m;
  std::sort(by_distance.begin(), by_distance.end(),
            [&](int a, int b) { return local[a].norm() < local[b].norm(); });
  Motion input = truth;
  for (int f = 0; f < 40; ++f) input.observed(f, 0) = false;
  for (int f = 11; f < 40; f += 2)
    for (int i = 0; i < 20; ++i) input.observed(f, by_distance[i]) = false;
  SessionOptions o = Options(30);
  auto filled = FillByStreaming(input, o);
  ASSERT_TRUE(filled.ok()) << filled.status().ToString();
  EXPECT_EQ(filled->states[11][0], MarkerState::kFilled);
  EXPECT_EQ(filled->states[12][0], MarkerState::kFilled);
  EXPECT_LT(MaxError(truth, filled->motion, 0, 10, 40), 1e-6);
}

// A marker not yet seen is carried back from the lookahead's first sight of
// it with the markers that moved most rigidly with it while the lookahead saw
// it, not merely the nearest. Here marker 0 and markers 1-4 (80-110 mm away)
// are one rigid segment that travels and turns; markers 5-8 (20-35 mm from
// marker 0) are on a segment swinging about a joint beside it. Marker 0 is
// first seen at frame 40 (lookahead 30): from frame 20 on the lookahead has
// seen it in 10 frames or more, and the carry with its own segment is exact;
// ranked by distance alone (a huge sight_proximity_weight), the swinging
// markers drag it along.
TEST(Session, AMarkerNotYetSeenIsCarriedWithTheMarkersThatMovedRigidlyWithIt) {
  Motion truth;
  truth.rate_hz = 120.0;
  const int markers = 9;
  truth.labels.resize(markers);
  for (int m = 0; m < markers; ++m) truth.labels[m] = "M" + std::to_string(m);
  truth.Resize(100, markers);
  const Eigen::Vector3d own[5] = {{0, 0, 0}, {90, 0, 0}, {0, 100, 10}, {20, -10, 110}, {-60, 60, 40}};
  const Eigen::Vector3d joint(0, 0, -40);
  const Eigen::Vector3d swinging[4] = {{20, 5, -10}, {-5, 25, -5}, {10, -20, 15}, {-15, -10, 25}};
  for (int f = 0; f < 100; ++f) {
    const double time = f / truth.rate_hz;
    const Eigen::Matrix3d body = Eigen::AngleAxisd(1.2 * time, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    const Eigen::Vector3d travel(800.0 * time, 200.0 * time, 1000.0);
    const Eigen::Matrix3d swing =
        Eigen::AngleAxisd(1.2 * std::sin(6.0 * time - 1.5), Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
    for (int m = 0; m < markers; ++m) {
      const Eigen::Vector3d local = m < 5 ? own[m] : Eigen::Vector3d(joint + swing * (swinging[m - 5] - joint));
      truth.position_mm.block<1, 3>(f, 3 * m) = (body * local + travel).transpose();
      truth.observed(f, m) = true;
    }
  }
  Motion input = truth;
  for (int f = 0; f < 40; ++f) input.observed(f, 0) = false;
  SessionOptions o = Options(30);
  ASSERT_EQ(o.carry_neighbours, 4);
  auto filled = FillByStreaming(input, o);
  ASSERT_TRUE(filled.ok()) << filled.status().ToString();
  EXPECT_EQ(filled->states[25][0], MarkerState::kFilled);
  EXPECT_LT(MaxError(truth, filled->motion, 0, 20, 40), 1e-6);
  o.sight_proximity_weight = 1e3;
  auto nearest = FillByStreaming(input, o);
  ASSERT_TRUE(nearest.ok()) << nearest.status().ToString();
  EXPECT_GT(MaxError(truth, nearest->motion, 0, 20, 40), 5.0);
  o.sight_proximity_weight = -1;
  EXPECT_NE(o.Validate().message().find("sight_proximity_weight"), std::string::npos);
}

// A marker seen for its first frames only, then gone for most of the
// recording while its rigid segment travels and turns with the body, comes
// back where a long lookahead sees the return from the start. The window
// holds it only at the two ends of the gap, so its local model is fitted on
// a few poses and extrapolates, and plain interpolation runs straight through
// a travelling body. Carried rigidly with its nearest markers (its segment
// mates and one marker of another segment), its miss at the return taken
// out over the span, it stays within centimetres; without the carry
// (bridge_carry_frames 0) the fill is off by a decimetre.
TEST(Session, LongBridgeOfAMarkerTheWindowBarelySawMovesWithItsNearestMarkers) {
  const Motion truth = RigidBodies(720, 4, 120.0, 5);
  Motion input = truth;
  for (int f = 6; f < 680; ++f) input.observed(f, 1) = false;
  SessionOptions o = Options(700);
  o.window_frames = 700;
  ASSERT_EQ(o.bridge_carry_frames, 60);
  auto mean_error = [&](int carry_frames) {
    o.bridge_carry_frames = carry_frames;
    auto filled = FillByStreaming(input, o);
    EXPECT_TRUE(filled.ok()) << filled.status().ToString();
    if (!filled.ok()) return 1e9;
    double sum = 0;
    for (int f = 6; f < 680; ++f) {
      EXPECT_EQ(filled->states[f][1], MarkerState::kFilled) << "frame " << f;
      sum += (filled->motion.position_mm.block<1, 3>(f, 3) - truth.position_mm.block<1, 3>(f, 3)).norm();
    }
    return sum / 674;
  };
  const double with_carry = mean_error(60);
  const double without = mean_error(0);
  EXPECT_LT(with_carry, 25.0);  // 14.8: its fourth nearest marker is on another segment
  EXPECT_GT(without, 4.0 * with_carry);  // 112
  o.bridge_carry_frames = -1;
  EXPECT_NE(o.Validate().message().find("bridge_carry_frames"), std::string::npos);
}

// The local model is fused with the models on fewer of its neighbours
// (nested_models), by each model's residual times its leverage at the frame
// it fills. Here marker 0 sits on a rigid segment (markers 1-3) but slides by
// up to 8 mm with the angle of the next segment's joint, steeply within
// 0.2 rad and hardly beyond (skin over a joint). The window sees the joint
// within 0.2 rad. The model on all 5 neighbours (the segment and two markers
// across the joint) follows the slide there; where the gap takes the joint
// to 1.4 rad it extrapolates the slide along the swinging markers, and its
// leverage says so: the fusion leans on the model of the segment alone and
// misses by about a third less. Where the gap keeps the joint within what
// the window saw, the smaller models' weight costs the fusion under 1 mm
// (the trade docs/accuracy-rounds.md measures on recordings).
TEST(Session, LocalModelLeansOnFewerNeighboursWhereItExtrapolates) {
  auto body = [](double gap_angle) {
    Motion truth;
    truth.rate_hz = 120.0;
    truth.labels.resize(6);
    for (int m = 0; m < 6; ++m) truth.labels[m] = "M" + std::to_string(m);
    truth.Resize(400, 6);
    const Eigen::Vector3d own[4] = {{0, 0, 0}, {40, 0, 0}, {0, 40, 10}, {10, 10, 45}};
    const Eigen::Vector3d across[2] = {{120, 10, 20}, {150, -20, 30}};
    for (int f = 0; f < 400; ++f) {
      const double time = f / truth.rate_hz;
      const double angle =
          f < 240 || gap_angle == 0 ? 0.2 * std::sin(3.0 * time) : gap_angle * std::min(1.0, (f - 240) / 60.0);
      const Eigen::Matrix3d joint = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
      for (int k = 0; k < 4; ++k) {
        Eigen::Vector3d p = own[k];
        if (k == 0) p += Eigen::Vector3d(8.0 * std::tanh(angle / 0.2), 0, 0);
        truth.position_mm.block<1, 3>(f, 3 * k) = p.transpose();
      }
      for (int k = 0; k < 2; ++k) truth.position_mm.block<1, 3>(f, 3 * (4 + k)) = (joint * across[k]).transpose();
      for (int m = 0; m < 6; ++m) truth.observed(f, m) = true;
    }
    return truth;
  };
  SessionOptions o = Options(0);
  o.neighbours = 5;
  ASSERT_EQ(o.nested_models, 4);  // 3 models here: on 5, 4 and 3 neighbours
  auto error_with = [&](const Motion& truth, int models) {
    Motion input = truth;
    for (int f = 240; f < 400; ++f) input.observed(f, 0) = false;
    o.nested_models = models;
    auto filled = FillByStreaming(input, o);
    EXPECT_TRUE(filled.ok()) << filled.status().ToString();
    if (!filled.ok()) return 1e9;
    EXPECT_GT(filled->counters.local_fills, 0u);
    return MaxError(truth, filled->motion, 0, 240, 400);
  };
  const Motion out = body(1.4);
  const double out_fused = error_with(out, 4), out_alone = error_with(out, 1);
  const Motion in = body(0.0);
  const double in_fused = error_with(in, 4), in_alone = error_with(in, 1);
  std::printf("NESTED beyond the window's poses: fused %.2f mm, all neighbours alone %.2f mm; "
              "within them: %.2f, %.2f mm\n", out_fused, out_alone, in_fused, in_alone);
  EXPECT_LT(out_fused, 0.75 * out_alone);
  EXPECT_LT(in_fused, in_alone + 1.0);
  o.nested_models = 0;
  EXPECT_NE(o.Validate().message().find("nested_models"), std::string::npos);
}

// A bridge matches the marker's step per frame at both ends of a gap. Taken
// from the least-squares quadratic through 4 frames (the default), the step
// of a marker under constant acceleration is exact, and so is the bridge (a
// cubic Hermite with the true end slopes reproduces a parabola); the
// one-frame difference (bridge_step_frames = 2) is half a frame late at each
// end and bends the bridge off by more than 0.3 mm here.
TEST(Session, BridgeOfAnAcceleratingMarkerMatchesItsTrueStepAtBothEnds) {
  Motion truth;
  truth.rate_hz = 120.0;
  truth.labels = {"falling", "a", "b", "c"};
  truth.Resize(300, 4);
  for (int f = 0; f < 300; ++f) {
    const double time = f / truth.rate_hz;
    truth.position_mm.block<1, 3>(f, 0) = Eigen::RowVector3d(0.5 * 10000.0 * time * time, 100.0, 1000.0);
    truth.position_mm.block<1, 3>(f, 3) = Eigen::RowVector3d(0.0, 0.0, 1000.0);
    truth.position_mm.block<1, 3>(f, 6) = Eigen::RowVector3d(200.0, 0.0, 1000.0);
    truth.position_mm.block<1, 3>(f, 9) = Eigen::RowVector3d(0.0, 200.0, 1100.0);
    for (int m = 0; m < 4; ++m) truth.observed(f, m) = true;
  }
  Motion input = truth;
  for (int f = 100; f < 110; ++f) input.observed(f, 0) = false;
  SessionOptions o = Options(30);
  o.method = SessionMethod::kHold;  // plain interpolation only: no model in the way
  ASSERT_EQ(o.bridge_step_frames, 4);
  auto four = FillByStreaming(input, o);
  ASSERT_TRUE(four.ok()) << four.status().ToString();
  EXPECT_EQ(four->states[105][0], MarkerState::kFilled);
  EXPECT_LT(MaxError(truth, four->motion, 0, 100, 110), 1e-6);
  o.bridge_step_frames = 2;
  auto two = FillByStreaming(input, o);
  ASSERT_TRUE(two.ok()) << two.status().ToString();
  EXPECT_GT(MaxError(truth, two->motion, 0, 100, 110), 0.3);
  o.bridge_step_frames = 6;
  EXPECT_NE(o.Validate().message().find("bridge_step_frames"), std::string::npos);
}

TEST(Session, MarkerNeverSeenIsUnrecoverableAndZero) {
  Motion motion = RigidBodies(100, 2, 120.0, 6);
  for (int f = 0; f < 50; ++f) motion.observed(f, 3) = false;
  auto filled = FillByStreaming(motion, Options(0));
  ASSERT_TRUE(filled.ok());
  EXPECT_EQ(filled->states[10][3], MarkerState::kUnrecoverable);
  EXPECT_EQ((filled->motion.position_mm.block<1, 3>(10, 9).norm()), 0.0);
  EXPECT_EQ(filled->states[60][3], MarkerState::kObserved);
  EXPECT_GT(filled->counters.marker_unrecoverable, 0u);
}

TEST(Session, NanAndAbsurdValuesAreMissingAndCounted) {
  Motion motion = RigidBodies(200, 3, 120.0, 7);
  auto session = Session::Create(StreamInfo{"s", "", motion.labels, 120.0, {}}, Options(0));
  ASSERT_TRUE(session.ok());
  std::vector<RepairedFrame> out;
  for (int f = 0; f < 200; ++f) {
    Frame frame = motion.FrameAt(f);
    if (f == 150) frame.position_mm(0) = std::numeric_limits<double>::quiet_NaN();
    if (f == 151) frame.position_mm(4) = std::numeric_limits<double>::infinity();
    if (f == 152) frame.position_mm(7) = 1e12;
    ASSERT_TRUE((*session)->Push(frame, &out).ok());
  }
  EXPECT_EQ((*session)->counters().invalid_values, 3u);
  ASSERT_EQ(out.size(), 200u);
  EXPECT_NE(out[150].state[0], MarkerState::kObserved);
  EXPECT_TRUE(out[150].position_mm.allFinite());
  EXPECT_TRUE(out[152].position_mm.allFinite());
}

TEST(Session, FrameWithNoVisibleMarkerIsPredicted) {
  Motion motion = RigidBodies(200, 2, 120.0, 8);
  for (int m = 0; m < 8; ++m) motion.observed(120, m) = false;
  auto filled = FillByStreaming(motion, Options(0));
  ASSERT_TRUE(filled.ok());
  for (int m = 0; m < 8; ++m) EXPECT_EQ(filled->states[120][m], MarkerState::kPredicted);
  EXPECT_TRUE(filled->motion.position_mm.allFinite());
}

TEST(Session, RejectsFrameWithWrongMarkerCount) {
  Motion motion = RigidBodies(10, 2, 120.0, 9);
  auto session = Session::Create(StreamInfo{"s", "", motion.labels, 120.0, {}}, Options(0));
  ASSERT_TRUE(session.ok());
  Frame frame = motion.FrameAt(0);
  frame.observed.pop_back();
  std::vector<RepairedFrame> out;
  Status s = (*session)->Push(frame, &out);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ((*session)->counters().frames_in, 0u);
}

TEST(Session, OutputIsAPureFunctionOfTheInput) {
  Motion motion = RigidBodies(500, 4, 120.0, 10);
  auto cut = CutOcclusions(motion.observed, 120.0, OcclusionProtocol::kBurst, 3);
  ASSERT_TRUE(cut.ok());
  motion.observed = *cut;
  auto a = FillByStreaming(motion, Options(15));
  auto b = FillByStreaming(motion, Options(15));
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->motion.position_mm, b->motion.position_mm);
}

TEST(Session, BackgroundSolveAdoptedLateIsCounted) {
  // Only the global method fits a global model (and has a rank); the others'
  // solves compute the pair statistics alone.
  for (SessionMethod method : {SessionMethod::kLocal, SessionMethod::kGlobal}) {
    Motion motion = RigidBodies(200, 2, 120.0, 11);
    SessionOptions o = Options(0);
    o.method = method;
    o.solve_first_frames = 20;
    o.solve_adopt_delay_frames = 5;
    auto session = Session::Create(StreamInfo{"s", "", motion.labels, 120.0, {}}, o);
    ASSERT_TRUE(session.ok());
    std::vector<RepairedFrame> out;
    std::unique_ptr<WindowSolveJob> job;
    for (int f = 0; f < 60; ++f) {
      ASSERT_TRUE((*session)->Push(motion.FrameAt(f), &out).ok());
      if (!job) job = (*session)->TakeWindowSolve();
      if (job && f == 40) {  // 20 frames after it was prepared: late
        job->Run();
        (*session)->AdoptWindowSolve(std::move(job));
      }
    }
    const SessionCounters& c = (*session)->counters();
    EXPECT_EQ(c.solves_late, 1u) << SessionMethodName(method);
    EXPECT_EQ(c.solves_not_converged, 0u) << SessionMethodName(method);
    if (method == SessionMethod::kGlobal) {
      EXPECT_GE(c.current_rank, 1);
    } else {
      EXPECT_EQ(c.current_rank, 0);
    }
  }
}

// Prepare adopts a solve due at the next Push ahead of it (its fits are then
// made with the neighbours that solve ranks). A caller that also asks for a
// solve between Prepare and the next Push gets one exactly when it would
// without Prepare, also where a solve is taken as often as one is adopted
// (solve interval <= adopt delay): same solves, same output to the bit.
TEST(Session, SolveAdoptedByPrepareKeepsTheSolveSchedule) {
  Motion motion = RigidBodies(400, 6, 120.0, 12);
  auto cut = CutOcclusions(motion.observed, 120.0, OcclusionProtocol::kFlicker, 5);
  ASSERT_TRUE(cut.ok());
  motion.observed = *cut;
  SessionOptions o = Options(12);
  o.solve_first_frames = 30;
  o.solve_interval_frames = 10;
  o.solve_adopt_delay_frames = 10;
  struct Run {
    std::vector<RepairedFrame> frames;
    std::vector<int> taken_at;  // frames after which a solve was taken
    SessionCounters counters;
  };
  const auto replay = [&](bool prepare, Run* run) {
    auto session = Session::Create(StreamInfo{"s", "", motion.labels, 120.0, {}}, o);
    ASSERT_TRUE(session.ok());
    std::vector<RepairedFrame> out;
    const auto take = [&](int f) {
      if (auto job = (*session)->TakeWindowSolve()) {
        job->Run();
        (*session)->AdoptWindowSolve(std::move(job));
        run->taken_at.push_back(f);
      }
    };
    for (int f = 0; f < motion.frame_count(); ++f) {
      out.clear();
      ASSERT_TRUE((*session)->Push(motion.FrameAt(f), &out).ok());
      for (RepairedFrame& r : out) run->frames.push_back(std::move(r));
      if (prepare) (*session)->Prepare();
      take(f);
    }
    run->counters = (*session)->counters();
  };
  Run plain, prepared;
  ASSERT_NO_FATAL_FAILURE(replay(false, &plain));
  ASSERT_NO_FATAL_FAILURE(replay(true, &prepared));
  EXPECT_EQ(prepared.taken_at, plain.taken_at);
  EXPECT_GE(plain.taken_at.size(), 10u);
  EXPECT_EQ(prepared.counters.solves_adopted, plain.counters.solves_adopted);
  EXPECT_EQ(prepared.counters.solves_late, 0u);
  EXPECT_GT(prepared.counters.prepared_fits_taken, 0u);
  ASSERT_EQ(prepared.frames.size(), plain.frames.size());
  for (size_t i = 0; i < plain.frames.size(); ++i) {
    EXPECT_EQ(prepared.frames[i].position_mm, plain.frames[i].position_mm) << "frame " << i;
    EXPECT_EQ(prepared.frames[i].state, plain.frames[i].state) << "frame " << i;
  }
}

// Prepare makes the bridges' backtests and plain misses ahead where the
// frames they read are already pushed. Those of a gap whose return is the
// newest frame (the plain miss of the neighbours reads the frame after the
// return, not there yet), the frame pushed next, or later, are where that
// goes wrong first: gaps of every length around the lookahead, starting on
// every marker at other frames, give the same output to the bit with
// Prepare as without, and most of their bridges take Prepare's terms.
TEST(Session, PreparedBridgesOfGapsAroundTheLookaheadLeaveTheOutputBitForBit) {
  constexpr int kLookahead = 12;
  Motion truth = RigidBodies(700, 6, 120.0, 13);
  Motion input = truth;
  int start = 150;
  for (int len = kLookahead - 3; len <= kLookahead + 3; ++len) {
    for (int m = 0; m < input.marker_count(); m += 5) {
      for (int f = start; f < start + len; ++f) input.observed(f, m) = false;
    }
    start += len + 40;
  }
  SessionOptions o = Options(kLookahead);
  o.solve_first_frames = 60;
  const auto replay = [&](bool prepare, std::vector<RepairedFrame>* frames, SessionCounters* counters) {
    auto session = Session::Create(StreamInfo{"s", "", input.labels, 120.0, {}}, o);
    ASSERT_TRUE(session.ok());
    std::vector<RepairedFrame> out;
    for (int f = 0; f < input.frame_count(); ++f) {
      out.clear();
      ASSERT_TRUE((*session)->Push(input.FrameAt(f), &out).ok());
      for (RepairedFrame& r : out) frames->push_back(std::move(r));
      if (auto job = (*session)->TakeWindowSolve()) {
        job->Run();
        (*session)->AdoptWindowSolve(std::move(job));
      }
      if (prepare) (*session)->Prepare();
    }
    *counters = (*session)->counters();
  };
  std::vector<RepairedFrame> plain, prepared;
  SessionCounters plain_counters, prepared_counters;
  ASSERT_NO_FATAL_FAILURE(replay(false, &plain, &plain_counters));
  ASSERT_NO_FATAL_FAILURE(replay(true, &prepared, &prepared_counters));
  ASSERT_EQ(prepared.size(), plain.size());
  int differ = 0;
  for (size_t i = 0; i < plain.size(); ++i) {
    const bool same = prepared[i].position_mm == plain[i].position_mm && prepared[i].state == plain[i].state &&
                      prepared[i].error_mm == plain[i].error_mm;
    differ += same ? 0 : 1;
  }
  EXPECT_EQ(differ, 0);
  EXPECT_GT(plain_counters.local_backtests, 20u);
  EXPECT_EQ(prepared_counters.local_backtests, plain_counters.local_backtests);
  EXPECT_GE(2 * prepared_counters.local_backtests_prepared, prepared_counters.local_backtests)
      << prepared_counters.local_backtests_prepared << " of " << prepared_counters.local_backtests;
}

// A fit for a gap whose return the lookahead holds with bridge_step_frames
// frames after it does not read the newest frame (ReadsOf): the fit Prepare
// made without that frame serves as it is. So the emission of such a gap's
// first frame is the same whatever the newest frame holds, here another pose
// (every marker moved by its own 10-60 mm); a gap returning on the newest
// frame does read it.
TEST(Session, FitOfAGapSeenToReturnDoesNotReadTheNewestFrame) {
  constexpr int kLookahead = 12;
  const Motion truth = RigidBodies(400, 6, 120.0, 14);
  const auto first_frame_of_gap = [&](int gap_frames, bool moved) {
    Motion input = truth;
    const int start = 250;
    for (int f = start; f < start + gap_frames; ++f) input.observed(f, 5) = false;
    if (moved) {
      for (int k = 0; k < input.marker_count(); ++k)
        input.position_mm.block<1, 3>(start + kLookahead, 3 * k) +=
            Eigen::RowVector3d(10.0 + 2.0 * k, -5.0 - k, 3.0 * (k % 4));
    }
    SessionOptions o = Options(kLookahead);
    auto session = Session::Create(StreamInfo{"s", "", input.labels, 120.0, {}}, o);
    EXPECT_TRUE(session.ok());
    std::vector<RepairedFrame> out, all;
    for (int f = 0; f <= start + kLookahead; ++f) {
      out.clear();
      EXPECT_TRUE((*session)->Push(input.FrameAt(f), &out).ok());
      for (RepairedFrame& r : out) all.push_back(std::move(r));
      if (auto job = (*session)->TakeWindowSolve()) {
        job->Run();
        (*session)->AdoptWindowSolve(std::move(job));
      }
    }
    EXPECT_EQ(all.back().input.sequence, static_cast<uint64_t>(start));
    EXPECT_EQ(all.back().state[5], MarkerState::kFilled);
    return Eigen::Vector3d(all.back().position_mm.segment<3>(3 * 5));
  };
  // Back after 6 frames, 6 frames before the newest one: not read.
  EXPECT_EQ(first_frame_of_gap(6, true), first_frame_of_gap(6, false));
  // Back on the newest frame: read.
  EXPECT_NE(first_frame_of_gap(kLookahead, true), first_frame_of_gap(kLookahead, false));
}

TEST(Session, GlobalLowRankModelFillsWhenNoLocalModelIsAllowed) {
  Motion truth = RigidBodies(600, 4, 120.0, 12);
  Motion input = truth;
  for (int f = 300; f < 330; ++f) input.observed(f, 9) = false;
  SessionOptions o = Options(0);
  o.method = SessionMethod::kGlobal;
  auto filled = FillByStreaming(input, o);
  ASSERT_TRUE(filled.ok());
  EXPECT_GT(filled->counters.global_fills, 0u);
  EXPECT_EQ(filled->counters.local_fills, 0u);
  EXPECT_LT(MaxError(truth, filled->motion, 9, 300, 330), 50.0);
}

TEST(Session, OffsetAtTheGapStartFadesIntoTheModel) {
  // The marker's last frames before a 1.5 s causal gap carry a transient
  // 20 mm skin shift its segment mates do not show. Continuity carries it
  // into the gap; with offset_decay_frames it fades and the fill from 0.5 s
  // in is the rigid model again (within the bias the shifted frames leave in
  // its fit); with 0 it never fades.
  Motion truth = RigidBodies(600, 4, 120.0, 5);
  Motion input = truth;
  for (int f = 195; f < 200; ++f) input.position_mm(f, 3 * 6 + 2) += 20.0;
  for (int f = 200; f < 380; ++f) input.observed(f, 6) = false;
  SessionOptions fading = Options(0);
  fading.neighbours = 3;
  SessionOptions kept = fading;
  kept.offset_decay_frames = 0;
  auto a = FillByStreaming(input, fading);
  auto b = FillByStreaming(input, kept);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_LT(MaxError(truth, a->motion, 6, 260, 380), 2.5);
  EXPECT_GT(MaxError(truth, b->motion, 6, 260, 380), 15.0);
  // No jump at the gap start either way: the first fill is within the
  // shift of the last observation.
  EXPECT_LT((a->motion.position_mm.block<1, 3>(200, 18) - input.position_mm.block<1, 3>(199, 18)).norm(), 30.0);
}

// A long gap whose return the lookahead sees from its first frame. The
// marker's last frames carry a transient skin wobble (an offset growing 1 mm
// a frame) its segment mates do not show. The bridge lets the offset fade
// into the model and meets the return; a cubic Hermite over the whole span
// (bridge_hermite_frames beyond the gap) carries the wobble's step on and
// bulges by about 0.15 x 240 frames x 1 mm mid-gap.
TEST(Session, LongBridgeDoesNotCarryTheResidualStepAcrossTheGap) {
  Motion truth = RigidBodies(700, 4, 120.0, 5);
  Motion input = truth;
  for (int f = 190; f < 200; ++f) input.position_mm(f, 3 * 6) += 1.0 * (f - 189);
  for (int f = 200; f < 440; ++f) input.observed(f, 6) = false;
  SessionOptions o = Options(250);
  o.window_frames = 300;
  o.neighbours = 3;
  SessionOptions hermite = o;
  hermite.bridge_hermite_frames = 1e6;
  auto a = FillByStreaming(input, o);
  auto b = FillByStreaming(input, hermite);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->states[300][6], MarkerState::kFilled);
  EXPECT_LT(MaxError(truth, a->motion, 6, 260, 400), 3.0);
  EXPECT_GT(MaxError(truth, b->motion, 6, 260, 400), 15.0);
  // Both meet the return without a jump.
  for (const auto* f : {&*a, &*b}) {
    const Eigen::Vector3d last_fill = f->motion.position_mm.block<1, 3>(439, 18).transpose();
    const Eigen::Vector3d back = truth.position_mm.block<1, 3>(440, 18).transpose();
    const Eigen::Vector3d step_true = back - truth.position_mm.block<1, 3>(439, 18).transpose();
    EXPECT_LT((back - last_fill - step_true).norm(), 2.0);
  }
}

// Markers that vanish together cost at most the per-frame fit budget: the
// fits beyond max_fits_per_frame are quick ones, flagged deadline_missed, and
// each quick model is refitted in full on a later frame; the fills stay
// sub-millimetre on rigid segments.
TEST(Session, MarkersVanishingTogetherStayWithinTheFitBudget) {
  Motion truth = RigidBodies(600, 6, 120.0, 9);
  Motion input = OneMarkerPerSegmentGone(truth);
  SessionOptions o = Options(0);
  o.max_fits_per_frame = 2;
  o.max_refits_per_frame = 1;
  o.max_quick_fits_per_frame = 3;
  auto session = Session::Create(StreamInfo{"s", "", input.labels, 120.0, {}}, o);
  ASSERT_TRUE(session.ok()) << session.status().ToString();
  std::vector<RepairedFrame> out;
  uint64_t fits_before = 0, quick_before = 0;
  int flagged = 0;
  for (int f = 0; f < input.frame_count(); ++f) {
    const size_t before = out.size();
    ASSERT_TRUE((*session)->Push(input.FrameAt(f), &out).ok());
    auto job = (*session)->TakeWindowSolve();
    if (job) {
      job->Run();
      (*session)->AdoptWindowSolve(std::move(job));
    }
    const SessionCounters& c = (*session)->counters();
    EXPECT_LE(c.local_fits - fits_before, 5u) << "frame " << f;
    EXPECT_LE(c.quick_fits - quick_before, 3u) << "frame " << f;
    if (f == 300) {
      EXPECT_EQ(c.local_fits - fits_before, 5u) << "six gaps start: two full fits and three quick ones";
      EXPECT_EQ(c.quick_fits - quick_before, 3u);
    }
    for (size_t i = before; i < out.size(); ++i) flagged += out[i].deadline_missed ? 1 : 0;
    fits_before = c.local_fits;
    quick_before = c.quick_fits;
  }
  (*session)->Flush(&out);
  EXPECT_GE(flagged, 1);
  EXPECT_LE(flagged, 10) << "the backlog of six fits clears within a few frames";
  Motion filled = input;
  for (const RepairedFrame& r : out) filled.position_mm.row(static_cast<int>(r.input.sequence)) = r.position_mm.transpose();
  // The same input with a budget that never runs out: no quick fits. The
  // budgeted fills stay within a few mm of it (a marker over budget is
  // carried for a frame; the global model there missed by 19 mm).
  o.max_fits_per_frame = 12;
  o.max_quick_fits_per_frame = 0;
  auto full = FillByStreaming(input, o);
  ASSERT_TRUE(full.ok());
  EXPECT_EQ(full->counters.quick_fits, 0u);
  for (int s = 0; s < 6; ++s)
    EXPECT_LT(MaxError(truth, filled, 4 * s + 1, 300, 420), MaxError(truth, full->motion, 4 * s + 1, 300, 420) + 3.0)
        << "segment " << s;
}

// More refits due than the refit budget holds (6 markers gone together, a
// refit due every 2 frames, 1 refit per frame): the budget goes to the refits
// that waited, the longest-serving model first, so no marker's refit waits
// longer than the others' turns. In the stream's marker order the first two
// markers took every refit and the other four waited for the whole gap (118
// frames). The fills stay on the rigid segments.
TEST(Session, RefitsBeyondTheBudgetTakeTurns) {
  Motion truth = RigidBodies(600, 6, 120.0, 9);
  Motion input = OneMarkerPerSegmentGone(truth);
  SessionOptions o = Options(0);
  o.refit_interval_frames = 2;
  o.max_refits_per_frame = 1;
  auto filled = FillByStreaming(input, o);
  ASSERT_TRUE(filled.ok()) << filled.status().ToString();
  const SessionCounters& c = filled->counters;
  EXPECT_GT(c.refits_waited, 200u) << "3 refits due a frame, 1 taken";
  EXPECT_LE(c.longest_refit_wait, 6u) << "each marker's turn comes within 6 frames";
  EXPECT_GE(c.local_fits, 110u) << "a refit on nearly every frame of the gap";
  // A budget that never runs out: nothing waits. The fills are as close: one
  // marker is carried on the gap's first frame (6 fits at once, over the fit
  // budget), a miss that fades within the offset decay (30 frames).
  o.max_fits_per_frame = 12;
  o.max_refits_per_frame = 12;
  auto ample = FillByStreaming(input, o);
  ASSERT_TRUE(ample.ok());
  EXPECT_EQ(ample->counters.refits_waited, 0u);
  EXPECT_EQ(ample->counters.longest_refit_wait, 0u);
  for (int s = 0; s < 6; ++s) {
    EXPECT_LT(MaxError(truth, filled->motion, 4 * s + 1, 360, 420), 0.5) << "segment " << s;
    EXPECT_LT(MaxError(truth, filled->motion, 4 * s + 1, 300, 420), MaxError(truth, ample->motion, 4 * s + 1, 300, 420) + 3.0)
        << "segment " << s;
  }
}

// A model that still applies is not refitted mid-gap when the lookahead sees
// the marker back within the refit interval, though a better-ranked neighbour
// is back (in flicker, the neighbours' own gaps would otherwise refit it every
// few frames). Marker 1 is gone for 6 frames; its segment mate 0 for the
// first 2 of them. With refit_interval_frames = 0 (refit whenever the
// neighbours change) the frame 0 returns on refits marker 1's model.
TEST(Session, ModelIsNotRefittedMidGapWhenTheReturnIsNear) {
  Motion truth = RigidBodies(600, 6, 120.0, 9);
  Motion input = truth;
  for (int f = 300; f < 306; ++f) input.observed(f, 1) = false;
  for (int f = 300; f < 302; ++f) input.observed(f, 0) = false;
  SessionOptions o = Options(30);
  o.bridge_without_fit_frames = 0;  // marker 0's 2-frame gap fits a model too
  auto kept = FillByStreaming(input, o);
  ASSERT_TRUE(kept.ok()) << kept.status().ToString();
  o.refit_interval_frames = 0;
  auto refitted = FillByStreaming(input, o);
  ASSERT_TRUE(refitted.ok()) << refitted.status().ToString();
  EXPECT_EQ(kept->counters.local_fits, 2u) << "one fit per gap start";
  EXPECT_EQ(refitted->counters.local_fits, 3u) << "and one more where marker 0 is back";
  // Both models are of rigid segment mates: either fills exactly.
  EXPECT_LT(MaxError(truth, kept->motion, 1, 300, 306), 0.5);
  EXPECT_LT(MaxError(truth, refitted->motion, 1, 300, 306), 0.5);
}

// With a lookahead, the fits of markers that vanish together are made on the
// frames before, while the gap is only in the lookahead (fit_ahead_below): the
// gap's first frame fits nothing and flags no missed deadline, and every fill
// is as good as with models fitted on that frame. Without fitting ahead the
// same frame spends its whole budget (two full fits, three quick ones, one
// marker carried).
TEST(Session, GapsSeenInTheLookaheadAreFittedOnTheFramesBefore) {
  Motion truth = RigidBodies(600, 6, 120.0, 9);
  Motion input = OneMarkerPerSegmentGone(truth);
  struct Run {
    uint64_t fits_on_first = 0, quick = 0, ahead = 0;
    int flagged_near = 0;
    Motion filled;
  };
  auto run = [&](int fit_ahead_below) {
    SessionOptions o = Options(30);
    o.max_fits_per_frame = 2;
    o.max_refits_per_frame = 1;
    o.max_quick_fits_per_frame = 3;
    o.fit_ahead_below = fit_ahead_below;
    Run r;
    r.filled = input;
    auto session = Session::Create(StreamInfo{"s", "", input.labels, 120.0, {}}, o);
    EXPECT_TRUE(session.ok()) << session.status().ToString();
    std::vector<RepairedFrame> out;
    uint64_t fits_before = 0;
    for (int f = 0; f < input.frame_count(); ++f) {
      out.clear();
      EXPECT_TRUE((*session)->Push(input.FrameAt(f), &out).ok());
      if (auto job = (*session)->TakeWindowSolve()) {
        job->Run();
        (*session)->AdoptWindowSolve(std::move(job));
      }
      const SessionCounters& c = (*session)->counters();
      for (const RepairedFrame& e : out) {
        const int n = static_cast<int>(e.input.sequence);
        r.filled.position_mm.row(n) = e.position_mm.transpose();
        if (n == 300) r.fits_on_first = c.local_fits - fits_before;
        if (n >= 300 && n < 310 && e.deadline_missed) ++r.flagged_near;
      }
      fits_before = c.local_fits;
    }
    out.clear();
    (*session)->Flush(&out);
    for (const RepairedFrame& e : out)
      r.filled.position_mm.row(static_cast<int>(e.input.sequence)) = e.position_mm.transpose();
    r.quick = (*session)->counters().quick_fits;
    r.ahead = (*session)->counters().fits_ahead;
    return r;
  };
  const Run ahead = run(2);
  const Run now = run(0);
  EXPECT_EQ(ahead.fits_on_first, 0u);
  EXPECT_GE(ahead.ahead, 6u);
  EXPECT_EQ(ahead.flagged_near, 0);
  EXPECT_EQ(now.fits_on_first, 5u) << "six gaps start: two full fits and three quick ones";
  EXPECT_EQ(now.ahead, 0u);
  EXPECT_GE(now.flagged_near, 1);
  EXPECT_LT(ahead.quick, now.quick);
  // Each fill is as good as with the model fitted on the gap's first frame
  // (better for the marker that frame had no budget for).
  for (int s = 0; s < 6; ++s)
    EXPECT_LT(MaxError(truth, ahead.filled, 4 * s + 1, 300, 420), MaxError(truth, now.filled, 4 * s + 1, 300, 420) + 0.1)
        << "segment " << s;
}

// A body that first turns and travels as a whole (every pairwise distance
// constant up to `noise_mm` of measurement noise) for `still` frames, then
// moves its 6 segments (4 markers each) as well.
Motion StillThenMoving(int frames, int still, double noise_mm = 0.3) {
  const int segments = 6;
  const double rate = 120.0;
  std::mt19937_64 rng(21);
  std::normal_distribution<double> n(0.0, 1.0);
  Motion truth;
  truth.rate_hz = rate;
  truth.labels.resize(4 * segments);
  for (int m = 0; m < 4 * segments; ++m) truth.labels[m] = "M" + std::to_string(m);
  truth.Resize(frames, 4 * segments);
  std::vector<Eigen::Vector3d> local(4 * segments), centre(segments), axis(segments);
  for (int s = 0; s < segments; ++s) {
    centre[s] = Eigen::Vector3d(400.0 * std::cos(s), 400.0 * std::sin(s), 900.0 + 150.0 * s);
    axis[s] = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
    for (int k = 0; k < 4; ++k) local[4 * s + k] = 50.0 * Eigen::Vector3d(n(rng), n(rng), n(rng));
  }
  for (int f = 0; f < frames; ++f) {
    const double time = f / rate, moving = std::max(0.0, (f - still) / rate);
    const Eigen::Matrix3d body = Eigen::AngleAxisd(0.8 * time, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
                                 Eigen::AngleAxisd(0.3 * std::sin(time), Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Vector3d travel(300.0 * time, 200.0 * std::sin(time), 0.0);
    for (int s = 0; s < segments; ++s) {
      const Eigen::Matrix3d seg = Eigen::AngleAxisd(0.9 * std::sin(2.0 * moving), axis[s]).toRotationMatrix();
      for (int k = 0; k < 4; ++k) {
        const int m = 4 * s + k;
        const Eigen::Vector3d noise = noise_mm * Eigen::Vector3d(n(rng), n(rng), n(rng));
        truth.position_mm.block<1, 3>(f, 3 * m) = (body * (centre[s] + seg * local[m]) + travel + noise).transpose();
        truth.observed(f, m) = true;
      }
    }
  }
  return truth;
}

// One marker vanishes just as the segments start moving. While the window
// has only seen it with the body still, the distance std of every pair is
// noise; the proximity term ranks its own segment's markers first, so its
// model is of its segment mates and stays exact once the other segments move.
TEST(Session, NeighboursSeenOnlyStandingStillAreTheNearestOnes) {
  const int still = 360, gap_end = 480;
  const Motion truth = StillThenMoving(600, still);
  Motion input = truth;
  for (int f = still; f < gap_end; ++f) input.observed(f, 1) = false;
  auto fill = [&](double proximity_weight) {
    SessionOptions o = Options(0);
    o.window_frames = 480;
    o.neighbours = 3;
    o.proximity_weight = proximity_weight;
    auto filled = FillByStreaming(input, o);
    EXPECT_TRUE(filled.ok()) << filled.status().ToString();
    return MaxError(truth, filled->motion, 1, still, gap_end);
  };
  const double nearest = fill(SessionOptions().proximity_weight);
  const double std_only = fill(0.0);
  EXPECT_LT(nearest, 5.0) << "the model of its own segment's markers misses by noise only";
  EXPECT_GT(std_only, 4.0 * nearest) << "by distance std alone the neighbours are whichever noise ranks first";
}

// The same marker with the default 6 neighbours: its 3 segment mates rank
// first, 3 markers of other segments after them. Frames where the body only
// turned as one say nothing of how m follows the other 3 once their segments
// move (their design varies by the 0.1 mm of noise alone); the fit's ridge
// keeps m rigid with its first three neighbours in those directions. Least
// squares with a ridge towards 0 (the engine before) spreads m over all 6 and
// misses by 30 mm once the segments move; with the conditioning ridge alone
// towards the rigid model (ridge_noise_mm 0) by 16, with the noise-sized
// ridge by 7.
TEST(Session, ModelFittedStandingStillIsRigidWithItsFirstNeighbours) {
  const int still = 360, gap_end = 480;
  const Motion truth = StillThenMoving(600, still, 0.1);
  Motion input = truth;
  for (int f = still; f < gap_end; ++f) input.observed(f, 1) = false;
  for (int lookahead : {0, 30}) {
    auto fill = [&](double ridge_noise_mm) {
      SessionOptions o = Options(lookahead);
      o.window_frames = 480;
      o.ridge_noise_mm = ridge_noise_mm;
      auto filled = FillByStreaming(input, o);
      if (!filled.ok()) {
        ADD_FAILURE() << filled.status().ToString();
        return std::numeric_limits<double>::infinity();
      }
      EXPECT_GT(filled->counters.local_fits, 0);
      return MaxError(truth, filled->motion, 1, still, gap_end);
    };
    const double rigid = fill(SessionOptions().ridge_noise_mm);
    EXPECT_LT(rigid, 10.0) << "lookahead " << lookahead;
    EXPECT_LT(rigid, 0.5 * fill(0.0)) << "lookahead " << lookahead;
  }
}

// The same marker, with its 6 neighbours ranked by std alone: most are on
// other segments, and once those move the model extrapolates. Fitted on
// frames where they only turned as one, its design spans 3 of its 6
// directions, so its fit residual is noise-level however far the neighbours
// move; the error estimate must not be: it grows with the model's leverage.
TEST(Session, ErrorEstimateGrowsWhereTheLocalModelExtrapolates) {
  const int still = 360, gap_end = 480;
  const Motion truth = StillThenMoving(600, still);
  Motion input = truth;
  for (int f = still; f < gap_end; ++f) input.observed(f, 1) = false;
  // Causal: every gap frame predicted. With lookahead the last 30 are
  // bridged from the last predicted value, and start with its miss.
  for (int lookahead : {0, 30}) {
    SessionOptions o = Options(lookahead);
    o.window_frames = 480;
    o.proximity_weight = 0.0;
    auto filled = FillByStreaming(input, o);
    ASSERT_TRUE(filled.ok()) << filled.status().ToString();
    int big = 0, flagged = 0, bridged = 0;
    for (int f = still; f < gap_end; ++f) {
      const MarkerState state = filled->states[f][1];
      ASSERT_EQ(state, f < gap_end - lookahead ? MarkerState::kPredicted : MarkerState::kFilled) << f;
      const double e = (filled->motion.position_mm.block<1, 3>(f, 3) - truth.position_mm.block<1, 3>(f, 3)).norm();
      if (e < 20.0) continue;
      ++big;
      if (state == MarkerState::kFilled) ++bridged;
      if (filled->error_mm(f, 1) >= e / 3.0) ++flagged;
    }
    ASSERT_GT(big, 30) << "the scenario must make the model miss";
    if (lookahead > 0) {
      ASSERT_GT(bridged, 10) << "and the bridge start with the miss";
    }
    EXPECT_GT(flagged, big * 9 / 10) << "misses over 20 mm estimated within 3x, lookahead " << lookahead;
  }
}

TEST(SessionOptions, ValidateNamesTheBadField) {
  SessionOptions o;
  o.offset_decay_frames = -1;
  EXPECT_NE(o.Validate().message().find("offset_decay_frames"), std::string::npos);
  o = SessionOptions();
  o.bridge_hermite_frames = -1;
  EXPECT_NE(o.Validate().message().find("bridge_hermite_frames"), std::string::npos);
  o = SessionOptions();
  o.neighbours = 1;
  EXPECT_NE(o.Validate().message().find("neighbours"), std::string::npos);
  o = SessionOptions();
  o.lookahead_frames = -1;
  EXPECT_NE(o.Validate().message().find("lookahead_frames"), std::string::npos);
  o = SessionOptions();
  o.max_fits_per_frame = 0;
  EXPECT_NE(o.Validate().message().find("max_fits_per_frame"), std::string::npos);
  o = SessionOptions();
  o.max_refits_per_frame = o.max_fits_per_frame + 1;
  EXPECT_NE(o.Validate().message().find("max_refits_per_frame"), std::string::npos);
  o = SessionOptions();
  o.quick_fit_frames = 1;
  EXPECT_NE(o.Validate().message().find("quick_fit_frames"), std::string::npos);
  o = SessionOptions();
  o.fit_ahead_below = -1;
  EXPECT_NE(o.Validate().message().find("fit_ahead_below"), std::string::npos);
  o = SessionOptions();
  o.bridge_without_fit_frames = -1;
  EXPECT_NE(o.Validate().message().find("bridge_without_fit_frames"), std::string::npos);
  o = SessionOptions();
  o.short_gap_fit_frames = -1;
  EXPECT_NE(o.Validate().message().find("short_gap_fit_frames"), std::string::npos);
  o = SessionOptions();
  o.causal_gap_fit_frames = -1;
  EXPECT_NE(o.Validate().message().find("causal_gap_fit_frames"), std::string::npos);
  o = SessionOptions();
  o.training_frames = 7;
  EXPECT_NE(o.Validate().message().find("training_frames"), std::string::npos);
  o = SessionOptions();
  o.proximity_weight = -0.1;
  EXPECT_NE(o.Validate().message().find("proximity_weight"), std::string::npos);
  o = SessionOptions();
  o.ridge_noise_mm = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(o.Validate().message().find("ridge_noise_mm"), std::string::npos);
}

TEST(SessionTiming, TimeConstantsBecomeFramesAtTheStreamRate) {
  SessionTiming t;
  t.lookahead_ms = 250;
  auto o = SessionOptionsFromTiming(175.0, t);
  ASSERT_TRUE(o.ok());
  EXPECT_EQ(o->lookahead_frames, 44);
  EXPECT_DOUBLE_EQ(o->offset_decay_frames, 43.75);
  EXPECT_DOUBLE_EQ(o->bridge_hermite_frames, 21.875);
  t.bridge_hermite_ms = -1;
  auto bad = SessionOptionsFromTiming(175.0, t);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("bridge_hermite_ms"), std::string::npos);
}

}  // namespace
}  // namespace mend::streaming
