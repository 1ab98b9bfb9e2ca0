#include "server/sequencer.h"

namespace mend::server {

const char* SequenceVerdictName(SequenceVerdict v) {
  switch (v) {
    case SequenceVerdict::kAccepted: return "accepted";
    case SequenceVerdict::kDuplicate: return "duplicate";
    case SequenceVerdict::kTooLate: return "too_late";
  }
  return "unknown";
}

SequenceVerdict Sequencer::Offer(IngestedFrame frame, std::vector<IngestedFrame>* released) {
  const uint64_t seq = frame.frame.sequence;
  if (!started_) {
    started_ = true;
    next_ = seq;
  }
  if (seq < next_) {
    return InRememberedGap(seq) ? SequenceVerdict::kTooLate : SequenceVerdict::kDuplicate;
  }
  if (seq == next_) {
    released->push_back(std::move(frame));
    ++next_;
    ReleaseConsecutive(released);
    return SequenceVerdict::kAccepted;
  }
  if (held_.count(seq)) return SequenceVerdict::kDuplicate;
  held_.emplace(seq, std::move(frame));
  while (static_cast<int>(held_.size()) > reorder_frames_) {
    DeclareGapUpTo(held_.begin()->first);
    ReleaseConsecutive(released);
  }
  return SequenceVerdict::kAccepted;
}

void Sequencer::Flush(std::vector<IngestedFrame>* released) {
  while (!held_.empty()) {
    DeclareGapUpTo(held_.begin()->first);
    ReleaseConsecutive(released);
  }
}

void Sequencer::CloseAt(uint64_t last_sequence) {
  if (!started_ || !held_.empty()) return;
  if (last_sequence >= next_) DeclareGapUpTo(last_sequence + 1);
}

void Sequencer::Reset() {
  started_ = false;
  next_ = 0;
  held_.clear();
  recent_gaps_.clear();
}

void Sequencer::DeclareGapUpTo(uint64_t first_present) {
  if (first_present <= next_) return;
  gap_frames_ += first_present - next_;
  ++gaps_;
  recent_gaps_.push_back(Gap{next_, first_present});
  if (static_cast<int>(recent_gaps_.size()) > kRememberedGaps) recent_gaps_.pop_front();
  next_ = first_present;
}

void Sequencer::ReleaseConsecutive(std::vector<IngestedFrame>* released) {
  auto it = held_.begin();
  while (it != held_.end() && it->first == next_) {
    released->push_back(std::move(it->second));
    ++next_;
    it = held_.erase(it);
  }
}

bool Sequencer::InRememberedGap(uint64_t sequence) const {
  for (const Gap& g : recent_gaps_)
    if (sequence >= g.begin && sequence < g.end) return true;
  return false;
}

}  // namespace mend::server
