#include "client/motion_io.h"

#include <gtest/gtest.h>

#include "streaming/motion.h"
#include "tests/client/format_test_util.h"

namespace mend::client {
namespace {

using testing::SharedData;
using testing::TempPath;

streaming::Motion MustRead(const std::string& path) {
  auto m = ReadMotion(path);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  return m.ok() ? std::move(*m) : streaming::Motion{};
}

void ExpectSame(const streaming::Motion& a, const streaming::Motion& b) {
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.rate_hz, b.rate_hz);
  ASSERT_EQ(a.frame_count(), b.frame_count());
  EXPECT_TRUE((a.observed == b.observed).all());
  EXPECT_TRUE(a.position_mm == b.position_mm);
}

TEST(MotionIo, ChoosesTheFormatByExtension) {
  EXPECT_EQ(*MotionFormatForPath("a/b.c3d"), MotionFormat::kC3d);
  EXPECT_EQ(*MotionFormatForPath("B.C3D"), MotionFormat::kC3d);
  EXPECT_EQ(*MotionFormatForPath("x.trc"), MotionFormat::kTrc);
  EXPECT_EQ(*MotionFormatForPath("x.Csv"), MotionFormat::kCsv);
  for (const char* bad : {"x.txt", "c3d", "dir.c3d/file", ""}) {
    auto f = MotionFormatForPath(bad);
    ASSERT_FALSE(f.ok()) << bad;
    EXPECT_EQ(f.status().code(), StatusCode::kInvalidArgument);
  }
  auto r = ReadMotion(TempPath("x.bvh"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("unknown motion file extension"), std::string::npos);
}

// The facts of ../shared/data/README.md.
TEST(MotionIo, SharedRecordingsHaveTheDocumentedFacts) {
  {
    const streaming::Motion m = MustRead(SharedData("85_02.c3d"));
    EXPECT_EQ(m.frame_count(), 810);
    EXPECT_EQ(m.rate_hz, 120.0);
    ASSERT_EQ(m.marker_count(), 41);  // labels[0] below
    EXPECT_EQ(m.labels[0], "Male:LFWT");
    EXPECT_EQ(streaming::ComputeGapReport(m.observed).gap_count, 0);
  }
  {
    streaming::Motion m = MustRead(SharedData("HDM_mm_01-02_03_120.c3d"));
    EXPECT_EQ(m.frame_count(), 3990);
    EXPECT_EQ(m.rate_hz, 120.0);
    EXPECT_EQ(m.marker_count(), 44);
    EXPECT_EQ(DropUnlabelledChannels(&m), (std::vector<std::string>{"*0", "*1", "*2"}));
    EXPECT_EQ(m.marker_count(), 41);
    EXPECT_EQ(streaming::ComputeGapReport(m.observed).gap_count, 0);
  }
  {
    const streaming::Motion m = MustRead(SharedData("03_rolling.c3d"));
    EXPECT_EQ(m.frame_count(), 2305);
    EXPECT_EQ(m.rate_hz, 175.0);
    EXPECT_EQ(m.marker_count(), 68);
    const streaming::GapReport r = streaming::ComputeGapReport(m.observed);
    EXPECT_NEAR(r.missing_fraction(), 0.23, 0.005);
    EXPECT_EQ(r.gap_count, 215);
    EXPECT_EQ(r.gap_lengths[r.gap_lengths.size() / 2], 108);
    EXPECT_EQ(r.gap_lengths.back(), 1895);
    EXPECT_EQ(r.max_missing_in_one_frame, 30);
  }
}

TEST(MotionIo, ConvertsThroughEveryFormatWithoutLoss) {
  const streaming::Motion original = MustRead(SharedData("03_rolling.c3d"));
  const std::string csv = TempPath("r.csv"), trc = TempPath("r.trc"), c3d = TempPath("r.c3d");
  ASSERT_TRUE(WriteMotion(csv, original).ok());
  const streaming::Motion from_csv = MustRead(csv);
  ASSERT_TRUE(WriteMotion(trc, from_csv).ok());
  const streaming::Motion from_trc = MustRead(trc);
  ASSERT_TRUE(WriteMotion(c3d, from_trc).ok());
  ExpectSame(original, MustRead(c3d));
}

TEST(MotionIo, WriteErrorsNameThePath) {
  streaming::Motion m;
  m.rate_hz = 100;
  m.Resize(2, 1);
  m.labels = {"A"};
  const std::string path = TempPath("no_such_dir") + "/x.csv";
  Status s = WriteMotion(path, m);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find(path), std::string::npos);
  m.labels = {"A", "B"};  // labels disagree with the matrix
  s = WriteMotion(TempPath("bad.c3d"), m);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
}

TEST(MotionIo, DropUnlabelledChannelsKeepsTheRestAndRenumbersBones) {
  streaming::Motion m;
  m.rate_hz = 100;
  m.Resize(3, 4);
  m.labels = {"*0", "A", "*1", "B"};
  for (int k = 0; k < 4; ++k) {
    m.observed(1, k) = true;
    m.position_mm.row(1).segment(3 * k, 3) << 10.0 * k, 10.0 * k + 1, 10.0 * k + 2;
  }
  m.observed(2, 3) = true;
  m.skeleton = {{1, 3, 250.0}, {0, 1, 0.0}, {2, 3, 0.0}};
  const auto dropped = DropUnlabelledChannels(&m);
  EXPECT_EQ(dropped, (std::vector<std::string>{"*0", "*1"}));
  ASSERT_EQ(m.marker_count(), 2);
  EXPECT_EQ(m.labels, (std::vector<std::string>{"A", "B"}));
  EXPECT_EQ(m.position_mm.cols(), 6);
  EXPECT_EQ(m.position_mm(1, 0), 10.0);
  EXPECT_EQ(m.position_mm(1, 5), 32.0);
  EXPECT_TRUE(m.observed(2, 1));
  EXPECT_FALSE(m.observed(2, 0));
  ASSERT_EQ(m.skeleton.size(), 1u);
  EXPECT_EQ(m.skeleton[0].a, 0);
  EXPECT_EQ(m.skeleton[0].b, 1);
  EXPECT_EQ(m.skeleton[0].length_mm, 250.0);
  EXPECT_TRUE(DropUnlabelledChannels(&m).empty());
  EXPECT_FALSE(IsUnlabelledChannel("A*"));
  EXPECT_TRUE(IsUnlabelledChannel("*12"));
}

}  // namespace
}  // namespace mend::client
