#include "client/trc.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "client/c3d.h"
#include "client/format_util.h"
#include "tests/client/format_test_util.h"

namespace mend::client {
namespace {

using testing::SharedData;
using testing::TempPath;

streaming::Motion Rolling() {
  auto m = ReadC3dFile(SharedData("03_rolling.c3d"));
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  return m.ok() ? std::move(*m) : streaming::Motion{};
}

// A TRC as OpenSim tools write it: metres, a blank line after the header,
// a missing marker as empty cells, and a row whose trailing cells are left out.
const char* kOpenSimTrc =
    "PathFileType\t4\t(X/Y/Z)\twalk.trc\n"
    "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\t"
    "OrigNumFrames\n"
    "60.00\t60.00\t3\t2\tm\t60.00\t1\t3\n"
    "Frame#\tTime\tRASI\t\t\tLASI\t\t\n"
    "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
    "\n"
    "1\t0.000\t0.1\t0.2\t0.3\t1.5\t-2.25\t1\n"
    "2\t0.017\t\t\t\t1.5\t-2.25\t1.125\n"
    "3\t0.033\t0.125\t0.25\t0.5\n";

TEST(TrcReader, ReadsOpenSimStyleFileInMetres) {
  auto m = ReadTrcFromString(kOpenSimTrc, "walk.trc");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->frame_count(), 3);
  EXPECT_EQ(m->rate_hz, 60.0);
  EXPECT_EQ(m->labels, (std::vector<std::string>{"RASI", "LASI"}));
  EXPECT_TRUE(m->observed(0, 0));
  EXPECT_DOUBLE_EQ(m->position_mm(0, 0), 100.0);
  EXPECT_DOUBLE_EQ(m->position_mm(0, 4), -2250.0);
  EXPECT_FALSE(m->observed(1, 0));
  EXPECT_TRUE(m->observed(1, 1));
  EXPECT_DOUBLE_EQ(m->position_mm(1, 5), 1125.0);
  EXPECT_TRUE(m->observed(2, 0));
  EXPECT_FALSE(m->observed(2, 1));
}

TEST(TrcReader, NanCellsAreMissing) {
  std::string text = kOpenSimTrc;
  text.replace(text.find("0.1\t0.2\t0.3"), 11, "NaN\tNaN\tNaN");
  auto m = ReadTrcFromString(text, "nan.trc");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_FALSE(m->observed(0, 0));
  EXPECT_EQ(m->position_mm(0, 0), 0.0);
}

TEST(TrcWriter, RoundTripIsExactOnARealRecording) {
  const streaming::Motion original = Rolling();
  const std::string path = TempPath("rolling.trc");
  ASSERT_TRUE(WriteTrcFile(path, original).ok());
  auto back = ReadTrcFile(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->labels, original.labels);
  EXPECT_EQ(back->rate_hz, original.rate_hz);
  EXPECT_TRUE((back->observed == original.observed).all());
  EXPECT_TRUE(back->position_mm == original.position_mm);
}

TEST(TrcWriter, WritesTheOpenSimHeader) {
  streaming::Motion m;
  m.rate_hz = 120;
  m.Resize(2, 2);
  m.labels = {"A", "B"};
  m.observed(0, 0) = true;
  m.position_mm.row(0).head(3) << 1.5, -2, 3.25;
  auto text = WriteTrcToString(m, "dir/out.trc");
  ASSERT_TRUE(text.ok());
  const auto lines = SplitLines(*text);
  ASSERT_GE(lines.size(), 8u);
  EXPECT_EQ(lines[0], "PathFileType\t4\t(X/Y/Z)\tout.trc");
  EXPECT_EQ(lines[2], "120\t120\t2\t2\tmm\t120\t1\t2");
  EXPECT_EQ(lines[3], "Frame#\tTime\tA\t\t\tB\t\t");
  EXPECT_EQ(lines[4], "\t\tX1\tY1\tZ1\tX2\tY2\tZ2");
  EXPECT_EQ(lines[5], "");
  EXPECT_EQ(lines[6], "1\t0\t1.5\t-2\t3.25\t\t\t");
  EXPECT_EQ(lines[7], "2\t0.008333333333333333\t\t\t\t\t\t");
}

TEST(TrcWriter, RejectsLabelsWithTabs) {
  streaming::Motion m;
  m.rate_hz = 120;
  m.Resize(1, 1);
  m.labels = {"a\tb"};
  auto r = WriteTrcToString(m, "x.trc");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
}

void ExpectTrcError(const std::string& text, const std::string& needle) {
  auto m = ReadTrcFromString(text, "bad.trc");
  ASSERT_FALSE(m.ok()) << "expected '" << needle << "'";
  EXPECT_NE(m.status().message().find("bad.trc"), std::string::npos) << m.status().message();
  EXPECT_NE(m.status().message().find(needle), std::string::npos) << m.status().message();
}

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

TEST(TrcReader, MalformedFilesAreClearErrors) {
  ExpectTrcError("", "empty file");
  ExpectTrcError("hello\n", "PathFileType");
  ExpectTrcError(Replace(kOpenSimTrc, "\t3\t2\tm", "\t5\t2\tm"), "NumFrames is 5 but the file has 3");
  ExpectTrcError(Replace(kOpenSimTrc, "\t3\t2\tm", "\t3\t3\tm"), "NumMarkers is 3");
  ExpectTrcError(Replace(kOpenSimTrc, "\tm\t60", "\tinch\t60"), "Units 'inch'");
  ExpectTrcError(Replace(kOpenSimTrc, "60.00\t60.00", "0\t60.00"), "DataRate");
  ExpectTrcError(Replace(kOpenSimTrc, "-2.25\t1.125", "-2.25\tabc"), ":8: column 8 ('abc')");
  ExpectTrcError(Replace(kOpenSimTrc, "-2.25\t1.125", "-2.25\t1.125\t9"), "row has 9 cells");
  ExpectTrcError(Replace(kOpenSimTrc, "-2.25\t1.125", "-2.25\tinf"), "infinite");
  ExpectTrcError(Replace(kOpenSimTrc, "2\t0.017", "x\t0.017"), "Frame# 'x'");
}

// Found by hand-checking the trc_reader fuzzer's invariants (input in
// tests/fuzz/regressions/trc_reader/): a finite value in metres times 1000
// overflowed to an infinite position in millimetres.
TEST(TrcReader, ValueThatOverflowsInMillimetresIsAnError) {
  ExpectTrcError(Replace(kOpenSimTrc, "-2.25\t1.125", "-2.25\t1e307"),
                 ":8: column 8 is too large to hold in millimetres");
}

// Found by the trc_reader fuzzer's round-trip invariant (input in
// tests/fuzz/regressions/trc_reader/): DataRate 5e-324 was accepted, and the
// writer then wrote Time = 1 / 5e-324 = inf, which no reader accepts.
TEST(TrcReader, ImplausiblySmallRateIsAnError) {
  ExpectTrcError(Replace(kOpenSimTrc, "60.00\t60.00", "5e-324\t60.00"), "DataRate '5e-324'");
  ExpectTrcError(Replace(kOpenSimTrc, "60.00\t60.00", "1e-7\t60.00"), "not a plausible rate");
}

TEST(TrcWriter, RefusesARateWhoseTimesOverflow) {
  streaming::Motion m;
  m.Resize(2, 1);
  m.labels = {"A"};
  m.rate_hz = 5e-324;
  auto r = WriteTrcToString(m, "x.trc");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("would overflow"), std::string::npos)
      << r.status().message();
  m.Resize(1, 1);  // one frame: its Time is 0
  EXPECT_TRUE(WriteTrcToString(m, "x.trc").ok());
}

// NumFrames guards against truncation: cutting the text anywhere before the
// last row starts (or right after its frame number) is an error. A cut inside
// the last row's numbers is indistinguishable from a shorter number.
TEST(TrcReader, TruncationBeforeTheLastRowIsAnError) {
  const std::string full = kOpenSimTrc;
  const size_t last_row = full.rfind("\n3\t") + 1;
  for (size_t n = 0; n < last_row + 2; ++n) {
    auto m = ReadTrcFromString(full.substr(0, n), "cut.trc");
    EXPECT_FALSE(m.ok()) << n;
  }
}

// Seeded byte mutations of a real TRC: every read returns ok or an error,
// never reads outside its input (checked by the sanitizer build).
TEST(TrcReader, SurvivesMutatedInput) {
  streaming::Motion m = Rolling();
  m.position_mm.conservativeResize(12, Eigen::NoChange);
  m.observed.conservativeResize(12, Eigen::NoChange);
  auto text = WriteTrcToString(m, "m.trc");
  ASSERT_TRUE(text.ok());
  std::mt19937 rng(6);
  std::uniform_int_distribution<size_t> where(0, text->size() - 1);
  const char alphabet[] = "\t\n\r0123456789.-+eE naXm";
  std::uniform_int_distribution<size_t> pick(0, sizeof(alphabet) - 2);
  int errors = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    std::string bytes = *text;
    for (int i = 0; i <= trial % 3; ++i) bytes[where(rng)] = alphabet[pick(rng)];
    auto r = ReadTrcFromString(bytes, "m.trc");
    if (!r.ok()) ++errors;
  }
  EXPECT_GT(errors, 0);
}

}  // namespace
}  // namespace mend::client
