#include "server/latency_histogram.h"

#include <algorithm>
#include <bit>
#include <cmath>

namespace mend::server {

int LatencyHistogram::BucketOf(int64_t value_ns) {
  if (value_ns < (int64_t(1) << kSubBits)) return value_ns < 0 ? 0 : static_cast<int>(value_ns);
  const uint64_t v = static_cast<uint64_t>(value_ns);
  int exponent = 63 - std::countl_zero(v);  // >= kSubBits
  if (exponent > kMaxExponent) return kBuckets - 1;
  const int shift = exponent - kSubBits;
  const int sub = static_cast<int>((v >> shift) & ((1u << kSubBits) - 1));
  return (1 << kSubBits) * (exponent - kSubBits + 1) + sub;
}

int64_t LatencyHistogram::BucketUpperEdge(int bucket) {
  constexpr int kSub = 1 << kSubBits;
  if (bucket < kSub) return bucket;
  const int exponent = bucket / kSub - 1 + kSubBits;
  const int sub = bucket % kSub;
  const int shift = exponent - kSubBits;
  const uint64_t low = (uint64_t(kSub + sub)) << shift;
  return static_cast<int64_t>(low + (uint64_t(1) << shift) - 1);
}

void LatencyHistogram::Record(int64_t value_ns) {
  if (value_ns < 0) value_ns = 0;
  ++counts_[BucketOf(value_ns)];
  if (count_ == 0 || value_ns < min_ns_) min_ns_ = value_ns;
  max_ns_ = std::max(max_ns_, value_ns);
  sum_ns_ += value_ns;
  ++count_;
}

void LatencyHistogram::Merge(const LatencyHistogram& other) {
  if (other.count_ == 0) return;
  for (int i = 0; i < kBuckets; ++i) counts_[i] += other.counts_[i];
  min_ns_ = count_ ? std::min(min_ns_, other.min_ns_) : other.min_ns_;
  max_ns_ = std::max(max_ns_, other.max_ns_);
  sum_ns_ += other.sum_ns_;
  count_ += other.count_;
}

void LatencyHistogram::Clear() { *this = LatencyHistogram(); }

int64_t LatencyHistogram::Percentile(double q) const {
  if (count_ == 0) return 0;
  q = std::clamp(q, 0.0, 1.0);
  // Smallest value v such that at least ceil(q * count) samples are <= v.
  const uint64_t rank = std::max<uint64_t>(1, static_cast<uint64_t>(std::ceil(q * double(count_))));
  uint64_t seen = 0;
  for (int i = 0; i < kBuckets; ++i) {
    seen += counts_[i];
    if (seen >= rank) return i == kBuckets - 1 ? max_ns_ : std::min(BucketUpperEdge(i), max_ns_);
  }
  return max_ns_;
}

}  // namespace mend::server
