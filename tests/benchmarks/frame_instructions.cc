// The instructions each frame's Push executes, counted by callgrind: a
// measure of the per-frame path that does not depend on the machine's phase
// (this VM's timed p99 moves by 1.5x between runs of the same build), for
// comparing two builds frame by frame. Run it through
// scripts/frame-instructions.sh, which runs it under valgrind and prints the
// quantiles over the frames; run directly it replays without counting.
//
// Usage: frame_instructions RECORDING PROTOCOL [WINDOW [LOOKAHEAD]]
// RECORDING is read with client::ReadMotion, PROTOCOL's occlusions are cut
// in (seed 1), and the cut recording is replayed twice through one Session
// (Reset between), as BM_RecordingReplay does with prepare:1: the window
// solves run inline between frames, and Session::Prepare after each frame,
// outside the count. Only the second replay's Push calls are counted, one
// callgrind dump per frame, so the code and data are as warm as a replay
// makes them.
#include <valgrind/callgrind.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "client/motion_io.h"
#include "streaming/occlusion.h"
#include "streaming/session.h"

int main(int argc, char** argv) {
  using namespace mend;
  using namespace mend::streaming;
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s RECORDING PROTOCOL [WINDOW [LOOKAHEAD]]\n", argv[0]);
    return 2;
  }
  auto truth = client::ReadMotion(argv[1]);
  if (!truth.ok()) {
    std::fprintf(stderr, "%s\n", truth.status().ToString().c_str());
    return 1;
  }
  auto protocol = ParseOcclusionProtocol(argv[2]);
  if (!protocol.ok()) {
    std::fprintf(stderr, "%s\n", protocol.status().ToString().c_str());
    return 2;
  }
  auto mask = CutOcclusions(truth->observed, truth->rate_hz, *protocol, 1);
  if (!mask.ok()) {
    std::fprintf(stderr, "%s\n", mask.status().ToString().c_str());
    return 1;
  }
  Motion cut = *truth;
  cut.observed = *mask;
  SessionOptions o;
  o.window_frames = argc > 3 ? std::atoi(argv[3]) : 240;
  o.lookahead_frames = argc > 4 ? std::atoi(argv[4]) : 30;
  auto session = Session::Create(StreamInfo{"frame_instructions", "", cut.labels, cut.rate_hz, cut.skeleton}, o);
  if (!session.ok()) {
    std::fprintf(stderr, "%s\n", session.status().ToString().c_str());
    return 2;
  }
  std::vector<Frame> frames;
  for (int f = 0; f < cut.frame_count(); ++f) frames.push_back(cut.FrameAt(f));
  std::vector<RepairedFrame> out;
  for (int replay = 0; replay < 2; ++replay) {
    (*session)->Reset();
    const bool count = replay == 1;
    for (const Frame& frame : frames) {
      out.clear();
      if (count) {
        CALLGRIND_ZERO_STATS;
        CALLGRIND_TOGGLE_COLLECT;
      }
      const Status status = (*session)->Push(frame, &out);
      if (count) {
        CALLGRIND_TOGGLE_COLLECT;
        CALLGRIND_DUMP_STATS;
      }
      if (!status.ok()) {
        std::fprintf(stderr, "%s\n", status.ToString().c_str());
        return 1;
      }
      if (auto job = (*session)->TakeWindowSolve()) {
        job->Run();
        (*session)->AdoptWindowSolve(std::move(job));
      }
      (*session)->Prepare();
    }
  }
  const SessionCounters& c = (*session)->counters();
  std::printf("%s %s: %llu frames, %llu local fits, %llu of them Prepare's\n", argv[1], argv[2],
              static_cast<unsigned long long>(c.frames_in), static_cast<unsigned long long>(c.local_fits),
              static_cast<unsigned long long>(c.prepared_fits_taken + c.prepared_return_fits_taken));
  return 0;
}
