#include "server/latency_histogram.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

namespace mend::server {
namespace {

TEST(LatencyHistogram, SmallValuesAreExact) {
  LatencyHistogram h;
  for (int v = 0; v < 64; ++v) h.Record(v);
  EXPECT_EQ(h.count(), 64u);
  EXPECT_EQ(h.Percentile(0.5), 31);
  EXPECT_EQ(h.Percentile(1.0), 63);
  EXPECT_EQ(h.max_ns(), 63);
}

TEST(LatencyHistogram, BucketsAreContiguousAndCoverTheirValues) {
  for (int b = 0; b + 1 < LatencyHistogram::kBuckets; ++b) {
    const int64_t edge = LatencyHistogram::BucketUpperEdge(b);
    ASSERT_EQ(LatencyHistogram::BucketOf(edge), b) << b;
    ASSERT_EQ(LatencyHistogram::BucketOf(edge + 1), b + 1) << b;
  }
}

TEST(LatencyHistogram, PercentilesWithinTwoPercentOfExact) {
  std::mt19937_64 rng(42);
  std::lognormal_distribution<double> dist(11.0, 1.5);  // ~60 us median
  std::vector<int64_t> values;
  LatencyHistogram h;
  for (int i = 0; i < 100000; ++i) {
    const auto v = static_cast<int64_t>(dist(rng));
    values.push_back(v);
    h.Record(v);
  }
  std::sort(values.begin(), values.end());
  for (double q : {0.5, 0.9, 0.99, 0.999}) {
    const int64_t exact = values[static_cast<size_t>(std::ceil(q * values.size())) - 1];
    const int64_t got = h.Percentile(q);
    EXPECT_GE(got, exact) << q;
    EXPECT_LE(got, exact + exact / 50 + 1) << q;
  }
  EXPECT_EQ(h.max_ns(), values.back());
  EXPECT_EQ(h.Percentile(1.0), values.back());
}

TEST(LatencyHistogram, NegativeAndHugeValuesAreClamped) {
  LatencyHistogram h;
  h.Record(-5);
  h.Record(int64_t(1) << 50);
  EXPECT_EQ(h.count(), 2u);
  EXPECT_EQ(h.Percentile(0.0), 0);
  EXPECT_EQ(h.max_ns(), int64_t(1) << 50);
  EXPECT_EQ(h.Percentile(1.0), int64_t(1) << 50);
}

TEST(LatencyHistogram, MergeEqualsRecordingBoth) {
  LatencyHistogram a, b, both;
  for (int i = 0; i < 1000; ++i) {
    a.Record(i * 37);
    both.Record(i * 37);
    b.Record(i * 1001);
    both.Record(i * 1001);
  }
  a.Merge(b);
  EXPECT_EQ(a.count(), both.count());
  for (double q : {0.1, 0.5, 0.99}) EXPECT_EQ(a.Percentile(q), both.Percentile(q));
  EXPECT_EQ(a.max_ns(), both.max_ns());
}

}  // namespace
}  // namespace mend::server
