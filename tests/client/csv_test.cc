#include "client/csv.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "client/c3d.h"
#include "client/format_util.h"
#include "tests/client/format_test_util.h"

namespace mend::client {
namespace {

using testing::SharedData;
using testing::TempPath;

streaming::Motion ReadC3d(const std::string& file) {
  auto m = ReadC3dFile(SharedData(file));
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

TEST(CsvWriter, RoundTripIsExactOnRealRecordings) {
  for (const char* file : {"85_02.c3d", "03_rolling.c3d"}) {
    SCOPED_TRACE(file);
    const streaming::Motion original = ReadC3d(file);
    const std::string path = TempPath(std::string(file) + ".csv");
    ASSERT_TRUE(WriteCsvFile(path, original).ok());
    auto back = ReadCsvFile(path);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    ExpectSame(original, *back);
  }
}

TEST(CsvWriter, HasExactlyTheDocumentedShape) {
  const streaming::Motion m = ReadC3d("85_02.c3d");
  auto text = WriteCsvToString(m, "85_02.csv");
  ASSERT_TRUE(text.ok());
  const auto lines = SplitLines(*text);
  ASSERT_EQ(lines.size(), 811u);
  EXPECT_TRUE(lines[0].starts_with(
      "frame,time,Male:LFWT_x,Male:LFWT_y,Male:LFWT_z,Male:RFWT_x,Male:RFWT_y,Male:RFWT_z,"))
      << lines[0].substr(0, 100);
  EXPECT_TRUE(lines[0].ends_with(",Male:RFIN_x,Male:RFIN_y,Male:RFIN_z"));
  EXPECT_EQ(SplitCells(lines[0], ',').size(), 2u + 3 * 41);
  EXPECT_EQ(lines[1].substr(0, 4), "0,0,");
  EXPECT_EQ(lines[2].substr(0, 23), "1,0.008333333333333333,");
  // A float32 value prints in its shortest exact double form.
  EXPECT_EQ(std::string(SplitCells(lines[1], ',')[2]), FormatExact(m.position_mm(0, 0)));
}

TEST(CsvWriter, MissingCoordinatesAreEmptyCells) {
  streaming::Motion m;
  m.rate_hz = 100;
  m.Resize(2, 2);
  m.labels = {"A", "B"};
  m.observed(0, 1) = true;
  m.position_mm.row(0).tail(3) << 1, 2.5, -3;
  auto text = WriteCsvToString(m, "x.csv");
  ASSERT_TRUE(text.ok());
  EXPECT_EQ(*text,
            "frame,time,A_x,A_y,A_z,B_x,B_y,B_z\n"
            "0,0,,,,1,2.5,-3\n"
            "1,0.01,,,,,,\n");
}

TEST(CsvWriter, AnyDoubleRoundTripsBitForBit) {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(-3000, 3000);
  streaming::Motion m;
  m.rate_hz = 119.88;
  m.Resize(50, 4);
  m.labels = {"a", "b_x", "c:d", "e"};
  for (int f = 0; f < 50; ++f) {
    for (int k = 0; k < 4; ++k) {
      m.observed(f, k) = (f + k) % 5 != 0;
      if (!m.observed(f, k)) continue;
      for (int c = 0; c < 3; ++c) m.position_mm(f, 3 * k + c) = u(rng);
    }
  }
  m.position_mm(1, 0) = 0.1;
  m.position_mm(1, 1) = -0.0;
  m.position_mm(1, 2) = 1e-300;
  m.position_mm(2, 0) = std::numeric_limits<double>::denorm_min();
  m.position_mm(2, 1) = std::numeric_limits<double>::max();
  auto text = WriteCsvToString(m, "r.csv");
  ASSERT_TRUE(text.ok());
  auto back = ReadCsvFromString(*text, "r.csv");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSame(m, *back);
  EXPECT_TRUE(std::signbit(back->position_mm(1, 1)));
}

TEST(CsvWriter, RejectsLabelsThatBreakTheShape) {
  streaming::Motion m;
  m.rate_hz = 100;
  m.Resize(1, 1);
  for (const char* bad : {"a,b", "a\"b", "", "line\nbreak", " padded"}) {
    m.labels = {bad};
    auto r = WriteCsvToString(m, "x.csv");
    EXPECT_FALSE(r.ok()) << bad;
  }
  m.labels = {"ok"};
  m.rate_hz = 0;
  EXPECT_FALSE(WriteCsvToString(m, "x.csv").ok());
}

TEST(CsvReader, NanReadsAsMissingAndSingleRowHasUnknownRate) {
  auto m = ReadCsvFromString("frame,time,A_x,A_y,A_z\n7,0.5,nan,1,2\n", "one.csv");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->frame_count(), 1);
  EXPECT_FALSE(m->observed(0, 0));
  EXPECT_EQ(m->rate_hz, 0.0);
}

TEST(CsvReader, AcceptsCrlfAndATrailingBlankLine) {
  auto m = ReadCsvFromString("frame,time,A_x,A_y,A_z\r\n0,0,1,2,3\r\n1,0.5,4,5,6\r\n\r\n", "w.csv");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->frame_count(), 2);
  EXPECT_EQ(m->rate_hz, 2.0);
  EXPECT_EQ(m->position_mm(1, 2), 6.0);
}

void ExpectCsvError(const std::string& text, const std::string& needle) {
  auto m = ReadCsvFromString(text, "bad.csv");
  ASSERT_FALSE(m.ok()) << "expected '" << needle << "'";
  EXPECT_EQ(m.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(m.status().message().find("bad.csv"), std::string::npos) << m.status().message();
  EXPECT_NE(m.status().message().find(needle), std::string::npos) << m.status().message();
}

TEST(CsvReader, MalformedFilesAreClearErrors) {
  const std::string head = "frame,time,A_x,A_y,A_z\n";
  ExpectCsvError("", "empty file");
  ExpectCsvError("x,y\n", "frame,time");
  ExpectCsvError("frame,time,A_x,A_y\n", "not a multiple of 3");
  ExpectCsvError("frame,time,A_x,A_y,B_z\n", "not <label>_x,<label>_y,<label>_z");
  ExpectCsvError("frame,time,_x,_y,_z\n", "not <label>_x");
  ExpectCsvError(head + "0,0,1,2\n", ":2: row has 4 cells but the header has 5");
  ExpectCsvError(head + "0,0,1,2,3,4\n", "row has 6 cells");
  ExpectCsvError(head + "0,0,1,2,x\n", "column 5 ('x') is not a number");
  ExpectCsvError(head + "0,0,1,2,inf\n", "infinite");
  ExpectCsvError(head + "0,0,1,2,3\n2,0.1,1,2,3\n", "frames must be consecutive");
  ExpectCsvError(head + "a,0,1,2,3\n", "frame 'a'");
  ExpectCsvError(head + "0,,1,2,3\n", "time ''");
  ExpectCsvError(head + "0,0,1,2,3\n1,0.1,1,2,3\n2,0.5,1,2,3\n", "evenly spaced");
  ExpectCsvError(head + "0,1,1,2,3\n1,0,1,2,3\n", "does not increase");
}

// Found by hand-checking the csv_reader fuzzer's invariants (inputs in
// tests/fuzz/regressions/csv_reader/): a time step so small that 1 / step
// overflows gave an infinite rate, and a first frame of LLONG_MAX overflowed
// the consecutive-frame check (undefined behaviour).
TEST(CsvReader, TinyTimeStepIsAnErrorNotAnInfiniteRate) {
  const std::string head = "frame,time,A_x,A_y,A_z\n";
  ExpectCsvError(head + "0,0,1,2,3\n1,5e-324,1,2,3\n", ":3: time step 5e-324 s is too small");
  ExpectCsvError(head + "0,0,1,2,3\n1,1e-310,1,2,3\n2,2e-310,1,2,3\n", "too small");
}

TEST(CsvReader, ImplausiblySlowRateIsAnError) {
  const std::string head = "frame,time,A_x,A_y,A_z\n";
  ExpectCsvError(head + "0,0,1,2,3\n1,1e7,1,2,3\n", "a frame rate of 1e-07 Hz is not plausible");
}

TEST(CsvWriter, RefusesARateWhoseTimesOverflow) {
  streaming::Motion m;
  m.Resize(2, 1);
  m.labels = {"A"};
  m.rate_hz = 5e-324;
  auto r = WriteCsvToString(m, "x.csv");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("would overflow"), std::string::npos)
      << r.status().message();
}

TEST(CsvReader, FrameNumbersAtTheEndOfTheIntegerRangeDoNotOverflow) {
  const std::string head = "frame,time,A_x,A_y,A_z\n";
  ExpectCsvError(head + "9223372036854775807,0,1,2,3\n-9223372036854775808,1,1,2,3\n",
                 "frame -9223372036854775808 follows frame 9223372036854775807");
  ExpectCsvError(head + "-9223372036854775808,0,1,2,3\n9223372036854775807,1,1,2,3\n",
                 "frames must be consecutive");
  auto m = ReadCsvFromString(head + "9223372036854775806,0,1,2,3\n9223372036854775807,0.01,1,2,3\n",
                             "end.csv");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->frame_count(), 2);
  EXPECT_EQ(m->rate_hz, 100.0);
}

// Seeded byte mutations of a real CSV: every read returns ok or an error,
// never reads outside its input (checked by the sanitizer build).
TEST(CsvReader, SurvivesMutatedInput) {
  streaming::Motion m = ReadC3d("03_rolling.c3d");
  m.position_mm.conservativeResize(12, Eigen::NoChange);
  m.observed.conservativeResize(12, Eigen::NoChange);
  auto text = WriteCsvToString(m, "m.csv");
  ASSERT_TRUE(text.ok());
  std::mt19937 rng(5);
  std::uniform_int_distribution<size_t> where(0, text->size() - 1);
  const char alphabet[] = ",\n\r0123456789.-+eE nax_";
  std::uniform_int_distribution<size_t> pick(0, sizeof(alphabet) - 2);
  int errors = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    std::string bytes = *text;
    for (int i = 0; i <= trial % 3; ++i) bytes[where(rng)] = alphabet[pick(rng)];
    auto r = ReadCsvFromString(bytes, "m.csv");
    if (!r.ok()) ++errors;
  }
  EXPECT_GT(errors, 0);
}

}  // namespace
}  // namespace mend::client
