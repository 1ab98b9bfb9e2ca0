// LatencyHistogram: a bounded log-linear histogram of durations in
// nanoseconds, for the percentiles mendd reports (p50/p99/p99.9/max).
//
// Values below 64 ns have their own bucket; above, each power of two is split
// into 64 equal buckets, so a reported percentile is within 1/64 (1.6%) of the
// true one (it is the upper edge of its bucket, capped by the exact maximum).
// Values beyond 2^40 ns (18 minutes) land in the last bucket; negative values
// count as 0. Memory is fixed (kBuckets counters, about 18 KB) whatever the
// number of samples; Record is O(1), Percentile O(kBuckets).
//
// Thread safety: none; callers serialize access.
#ifndef MEND_SERVER_LATENCY_HISTOGRAM_H_
#define MEND_SERVER_LATENCY_HISTOGRAM_H_

#include <array>
#include <cstdint>

namespace mend::server {

class LatencyHistogram {
 public:
  static constexpr int kSubBits = 6;                    // 64 buckets per power of two
  static constexpr int kMaxExponent = 40;               // 2^40 ns
  static constexpr int kBuckets = (1 << kSubBits) * (kMaxExponent - kSubBits + 2);

  void Record(int64_t value_ns);
  void Merge(const LatencyHistogram& other);
  void Clear();

  uint64_t count() const { return count_; }
  int64_t max_ns() const { return max_ns_; }
  int64_t min_ns() const { return count_ ? min_ns_ : 0; }
  double mean_ns() const { return count_ ? double(sum_ns_) / double(count_) : 0.0; }
  // The q-quantile (0 <= q <= 1), 0 when empty.
  int64_t Percentile(double q) const;

  // Bucket index of a value, and the largest value of a bucket (for tests).
  static int BucketOf(int64_t value_ns);
  static int64_t BucketUpperEdge(int bucket);

 private:
  std::array<uint64_t, kBuckets> counts_{};
  uint64_t count_ = 0;
  int64_t max_ns_ = 0;
  int64_t min_ns_ = 0;
  __int128 sum_ns_ = 0;
};

}  // namespace mend::server

#endif  // MEND_SERVER_LATENCY_HISTOGRAM_H_
