// Sequencer: puts one stream's frames back into sequence order before they
// reach its session, and says what to do with each arrival.
//
// Contract, for frames of one epoch offered one at a time:
//   * The first frame offered fixes the start; from then on `next` is the
//     sequence number the session expects.
//   * sequence == next: released at once, followed by every held frame that
//     is now consecutive.
//   * sequence > next: held (at most `reorder_frames` of them). When one more
//     would exceed that, the missing numbers below the smallest held frame are
//     declared a gap (counted in gap_frames() and gaps()) and the held frames
//     are released from there. With reorder_frames = 0 a gap is declared at
//     once.
//   * sequence < next, or equal to a held one: rejected. kTooLate when the
//     number was declared part of a gap (recently: the last kRememberedGaps
//     gaps are remembered), kDuplicate otherwise.
//   * Flush() releases every held frame in order (declaring the gaps between
//     them), as at the end of a stream.
// Every frame accepted is released exactly once, in increasing sequence order.
//
// Cost: O(log reorder_frames) per frame; memory: reorder_frames frames.
// Thread safety: none; the stream's serial queue owns it.
#ifndef MEND_SERVER_SEQUENCER_H_
#define MEND_SERVER_SEQUENCER_H_

#include <cstdint>
#include <deque>
#include <map>
#include <vector>

#include "server/ingested_frame.h"

namespace mend::server {

enum class SequenceVerdict {
  kAccepted,   // held or released; the sequencer owns it now
  kDuplicate,  // already released or held
  kTooLate,    // its number was already given up as a gap
};
const char* SequenceVerdictName(SequenceVerdict v);

class Sequencer {
 public:
  static constexpr int kRememberedGaps = 64;

  explicit Sequencer(int reorder_frames) : reorder_frames_(reorder_frames) {}

  // Offers one frame; appends the frames now in order to *released.
  SequenceVerdict Offer(IngestedFrame frame, std::vector<IngestedFrame>* released);
  // Releases every held frame in order.
  void Flush(std::vector<IngestedFrame>* released);
  // Declares frames up to and including `last_sequence` (the producer's last)
  // that never arrived a gap. Call after Flush() at the end of a stream.
  void CloseAt(uint64_t last_sequence);
  // Forgets held frames, remembered gaps and the start (a new epoch starts
  // anywhere); the gap counters keep counting.
  void Reset();

  bool started() const { return started_; }
  uint64_t next() const { return next_; }
  int held() const { return static_cast<int>(held_.size()); }
  uint64_t gap_frames() const { return gap_frames_; }  // sum of gap sizes
  uint64_t gaps() const { return gaps_; }              // number of gaps

 private:
  void DeclareGapUpTo(uint64_t first_present);
  void ReleaseConsecutive(std::vector<IngestedFrame>* released);
  bool InRememberedGap(uint64_t sequence) const;

  int reorder_frames_;
  bool started_ = false;
  uint64_t next_ = 0;
  std::map<uint64_t, IngestedFrame> held_;
  struct Gap {
    uint64_t begin;  // first missing
    uint64_t end;    // one past the last missing
  };
  std::deque<Gap> recent_gaps_;
  uint64_t gap_frames_ = 0;
  uint64_t gaps_ = 0;
};

}  // namespace mend::server

#endif  // MEND_SERVER_SEQUENCER_H_
