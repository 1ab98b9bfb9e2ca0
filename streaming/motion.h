// The library's data types for marker motion: one frame, a whole recording,
// and the per-marker states a repaired frame carries.
//
// One convention everywhere (STYLE.md): a window or recording is a
// frames x (3 * markers) matrix, frame-major, marker-interleaved x y z, in
// millimetres, plus an observed mask of frames x markers. Missing values never
// travel as NaN inside the library: the edges (file readers, the codec) decode
// NaN, (0,0,0) and negative residuals into the mask, and the value under a
// false mask entry is unspecified (writers of these types store 0).
#ifndef MEND_STREAMING_MOTION_H_
#define MEND_STREAMING_MOTION_H_

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace mend::streaming {

// frames x markers; true where the marker was seen.
using Mask = Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic>;

// What a repaired frame says about one marker.
enum class MarkerState : uint8_t {
  kObserved = 0,       // seen by the capture system; value passed through bit for bit
  kFilled = 1,         // missing; filled with context on both sides (the marker was seen again
                       // within the lookahead, or offline)
  kPredicted = 2,      // missing; predicted from the past (and other markers) only
  kUnrecoverable = 3,  // missing and no estimate possible (never seen yet); value is 0
};
const char* MarkerStateName(MarkerState s);

// A rigid segment between two markers (0-based indices into the labels).
struct Bone {
  int a = 0;
  int b = 0;
  double length_mm = 0.0;  // 0 = unknown, estimate from data
};

// What a producer says about a stream before its first frame.
struct StreamInfo {
  std::string stream_id;
  std::string source;               // free text: "Vicon Nexus", "mend replay 85_02.c3d"
  std::vector<std::string> labels;  // marker names in the order of every frame
  double rate_hz = 0.0;             // nominal capture rate
  std::vector<Bone> skeleton;       // optional
  int marker_count() const { return static_cast<int>(labels.size()); }
};

// One captured frame.
struct Frame {
  uint64_t sequence = 0;          // producer's frame number, +1 per frame
  int64_t capture_time_ns = 0;    // producer's clock
  Eigen::VectorXd position_mm;    // 3 * markers, x y z interleaved
  std::vector<uint8_t> observed;  // markers; 1 = seen
  Eigen::VectorXd residual_mm;    // optional (size 0 or markers): capture system's residual
  int marker_count() const { return static_cast<int>(observed.size()); }
};

// One frame as mend publishes it.
struct RepairedFrame {
  Frame input;                      // as received (after the edge decoded missing markers)
  Eigen::VectorXd position_mm;      // 3 * markers; observed entries equal input bit for bit
  std::vector<MarkerState> state;   // markers
  Eigen::VectorXf error_mm;         // markers; estimated 3D error, 0 for observed
  bool deadline_missed = false;     // the session published its best fill before finishing
};

// A whole recording (files, offline filling, evaluation).
struct Motion {
  std::vector<std::string> labels;
  double rate_hz = 0.0;
  Eigen::MatrixXd position_mm;  // frames x (3 * markers)
  Mask observed;                // frames x markers
  std::vector<Bone> skeleton;   // optional

  int frame_count() const { return static_cast<int>(position_mm.rows()); }
  int marker_count() const { return static_cast<int>(labels.size()); }
  // Resizes to frames x markers, everything missing and zero.
  void Resize(int frames, int markers);
  // Frame `f` as a Frame (sequence = f, capture time from the rate).
  Frame FrameAt(int f) const;
};

// Gap statistics of a recording, as `mend info` prints them.
struct GapReport {
  int64_t marker_frames = 0;
  int64_t missing_marker_frames = 0;
  int gap_count = 0;                 // maximal runs of missing frames per marker
  std::vector<int> gap_lengths;      // frames, one per gap, sorted ascending
  int max_missing_in_one_frame = 0;
  std::vector<int> missing_per_marker;  // frames missing, per marker
  double missing_fraction() const {
    return marker_frames ? double(missing_marker_frames) / double(marker_frames) : 0.0;
  }
};
GapReport ComputeGapReport(const Mask& observed);

}  // namespace mend::streaming

#endif  // MEND_STREAMING_MOTION_H_
