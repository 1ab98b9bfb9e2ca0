#include "server/sequencer.h"

#include <gtest/gtest.h>

#include <random>

namespace mend::server {
namespace {

IngestedFrame F(uint64_t sequence) {
  IngestedFrame f;
  f.frame.sequence = sequence;
  return f;
}

std::vector<uint64_t> Seqs(const std::vector<IngestedFrame>& frames) {
  std::vector<uint64_t> out;
  for (const auto& f : frames) out.push_back(f.frame.sequence);
  return out;
}

TEST(Sequencer, ReleasesInOrderFramesAtOnce) {
  Sequencer s(4);
  std::vector<IngestedFrame> out;
  for (uint64_t q = 100; q < 105; ++q) EXPECT_EQ(s.Offer(F(q), &out), SequenceVerdict::kAccepted);
  EXPECT_EQ(Seqs(out), (std::vector<uint64_t>{100, 101, 102, 103, 104}));
  EXPECT_EQ(s.held(), 0);
  EXPECT_EQ(s.gap_frames(), 0u);
}

TEST(Sequencer, PutsReorderedFramesBackInOrder) {
  Sequencer s(4);
  std::vector<IngestedFrame> out;
  for (uint64_t q : {0, 2, 3, 1, 4, 6, 5}) EXPECT_EQ(s.Offer(F(q), &out), SequenceVerdict::kAccepted);
  EXPECT_EQ(Seqs(out), (std::vector<uint64_t>{0, 1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(s.gap_frames(), 0u);
}

TEST(Sequencer, RejectsDuplicatesReleasedOrHeld) {
  Sequencer s(4);
  std::vector<IngestedFrame> out;
  EXPECT_EQ(s.Offer(F(0), &out), SequenceVerdict::kAccepted);
  EXPECT_EQ(s.Offer(F(0), &out), SequenceVerdict::kDuplicate);
  EXPECT_EQ(s.Offer(F(2), &out), SequenceVerdict::kAccepted);
  EXPECT_EQ(s.Offer(F(2), &out), SequenceVerdict::kDuplicate);
  EXPECT_EQ(Seqs(out), (std::vector<uint64_t>{0}));
}

TEST(Sequencer, DeclaresGapWhenReorderBufferOverflows) {
  Sequencer s(2);
  std::vector<IngestedFrame> out;
  s.Offer(F(0), &out);
  s.Offer(F(3), &out);  // 1, 2 missing
  s.Offer(F(4), &out);
  EXPECT_EQ(Seqs(out), (std::vector<uint64_t>{0}));
  s.Offer(F(5), &out);  // third held frame: give up on 1, 2
  EXPECT_EQ(Seqs(out), (std::vector<uint64_t>{0, 3, 4, 5}));
  EXPECT_EQ(s.gap_frames(), 2u);
  EXPECT_EQ(s.gaps(), 1u);
  EXPECT_EQ(s.Offer(F(1), &out), SequenceVerdict::kTooLate);
  EXPECT_EQ(s.Offer(F(4), &out), SequenceVerdict::kDuplicate);
}

TEST(Sequencer, ZeroReorderFramesSkipsGapsAtOnce) {
  Sequencer s(0);
  std::vector<IngestedFrame> out;
  s.Offer(F(10), &out);
  s.Offer(F(13), &out);
  EXPECT_EQ(Seqs(out), (std::vector<uint64_t>{10, 13}));
  EXPECT_EQ(s.gap_frames(), 2u);
  EXPECT_EQ(s.Offer(F(12), &out), SequenceVerdict::kTooLate);
}

TEST(Sequencer, FlushReleasesHeldFramesAcrossGaps) {
  Sequencer s(8);
  std::vector<IngestedFrame> out;
  for (uint64_t q : {0, 2, 5, 6}) s.Offer(F(q), &out);
  EXPECT_EQ(Seqs(out), (std::vector<uint64_t>{0}));
  s.Flush(&out);
  EXPECT_EQ(Seqs(out), (std::vector<uint64_t>{0, 2, 5, 6}));
  EXPECT_EQ(s.gap_frames(), 3u);  // 1, 3, 4
  EXPECT_EQ(s.gaps(), 2u);
  s.CloseAt(9);                   // the producer sent up to 9: 7, 8, 9 never came
  EXPECT_EQ(s.gap_frames(), 6u);
}

TEST(Sequencer, ResetStartsAnywhereButKeepsCounting) {
  Sequencer s(0);
  std::vector<IngestedFrame> out;
  s.Offer(F(5), &out);
  s.Offer(F(7), &out);
  s.Reset();
  EXPECT_EQ(s.Offer(F(0), &out), SequenceVerdict::kAccepted);
  EXPECT_EQ(s.gap_frames(), 1u);
}

// Any arrival order within the reorder window comes out complete and sorted.
TEST(Sequencer, ShuffledWithinWindowComesOutCompleteAndSorted) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const int window = 1 + trial % 6;
    std::vector<uint64_t> order(200);
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    // Shuffle inside blocks of `window` frames: never further apart than the window.
    for (size_t b = 1; b < order.size(); b += window)
      std::shuffle(order.begin() + b, order.begin() + std::min(order.size(), b + window), rng);
    Sequencer s(window);
    std::vector<IngestedFrame> out;
    for (uint64_t q : order) ASSERT_EQ(s.Offer(F(q), &out), SequenceVerdict::kAccepted);
    s.Flush(&out);
    ASSERT_EQ(out.size(), order.size());
    for (size_t i = 0; i < out.size(); ++i) ASSERT_EQ(out[i].frame.sequence, i);
    EXPECT_EQ(s.gap_frames(), 0u);
  }
}

}  // namespace
}  // namespace mend::server
