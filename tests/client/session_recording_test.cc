// The streaming session's fit budget on a real recording: the bundled 85_02
// with a burst cut in (40% of the markers vanish together, 3 times), replayed
// frame by frame as mendd runs it, window solves adopted on schedule.
#include <cstdio>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "client/motion_io.h"
#include "streaming/occlusion.h"
#include "streaming/session.h"

namespace mend::client {
namespace {

using streaming::Motion;
using streaming::RepairedFrame;
using streaming::Session;
using streaming::SessionCounters;
using streaming::SessionOptions;
using streaming::StreamInfo;

// A frame where no gap starts refits at most max_refits_per_frame local
// models (fits ahead for later gaps aside). In particular the markers of a
// burst, whose neighbours a solve adopted mid-gap ranks differently, keep
// their models until a frame has refit budget for them, instead of all
// refitting (and going to quick fits) on the frame the solve is adopted.
TEST(SessionOnRecording, FramesWithoutGapStartsKeepToTheRefitBudget) {
  auto read = ReadMotion(MEND_SOURCE_DIR "/data/85_02.c3d");
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  Motion cut = std::move(*read);
  DropUnlabelledChannels(&cut);
  auto mask = streaming::CutOcclusions(cut.observed, cut.rate_hz, streaming::OcclusionProtocol::kBurst, 1);
  ASSERT_TRUE(mask.ok()) << mask.status().ToString();
  cut.observed = *mask;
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

}  // namespace
}  // namespace mend::client
