#include "client/c3d.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "client/motion_io.h"
#include "streaming/motion.h"
#include "tests/client/format_test_util.h"

namespace mend::client {
namespace {

using testing::AsBytes;
using testing::GetF32;
using testing::GetU16;
using testing::PutF32;
using testing::PutU16;
using testing::ReadAll;
using testing::SharedData;
using testing::TempPath;
using testing::WriteAll;

constexpr size_t kBlock = 512;

streaming::Motion MustRead(const std::string& path, C3dFileInfo* info = nullptr) {
  auto m = ReadC3dFile(path, info);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  return m.ok() ? std::move(*m) : streaming::Motion{};
}

// The bytes of 85_02 as mend writes them (a known, simple layout to patch).
std::string Written85_02() {
  auto motion = ReadC3dFile(testing::Bundled85_02());
  EXPECT_TRUE(motion.ok());
  auto bytes = WriteC3dToBytes(*motion, "85_02.c3d");
  EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
  return bytes.ok() ? *bytes : std::string();
}

const C3dParameter& Param(const C3dFileInfo& info, const char* group, const char* name) {
  const C3dParameter* p = info.Find(group, name);
  EXPECT_NE(p, nullptr) << group << ":" << name;
  static const C3dParameter kNone;
  return p ? *p : kNone;
}

void ExpectSameMotion(const streaming::Motion& a, const streaming::Motion& b) {
  ASSERT_EQ(a.frame_count(), b.frame_count());
  ASSERT_EQ(a.marker_count(), b.marker_count());
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.rate_hz, b.rate_hz);
  EXPECT_TRUE((a.observed == b.observed).all());
  // Bit for bit, missing entries (stored as 0) included.
  EXPECT_TRUE(a.position_mm == b.position_mm);
}

// Reads `bytes` written to a file named `file` and expects `code` with a
// message naming the file and containing `needle`.
void ExpectError(const std::string& bytes, const std::string& file, StatusCode code,
                 const std::string& needle) {
  const std::string path = TempPath(file);
  WriteAll(path, bytes);
  auto m = ReadC3dFile(path);
  ASSERT_FALSE(m.ok()) << "expected an error containing '" << needle << "'";
  EXPECT_EQ(m.status().code(), code) << m.status().ToString();
  EXPECT_NE(m.status().message().find(file), std::string::npos) << m.status().message();
  EXPECT_NE(m.status().message().find(needle), std::string::npos) << m.status().message();
}

TEST(C3dReader, Reads85_02) {
  C3dFileInfo info;
  streaming::Motion m = MustRead(testing::Bundled85_02(), &info);
  EXPECT_EQ(m.frame_count(), 810);
  EXPECT_EQ(m.rate_hz, 120.0);
  ASSERT_EQ(m.marker_count(), 41);
  EXPECT_EQ(m.labels.front(), "Male:LFWT");
  EXPECT_EQ(m.labels.back(), "Male:RFIN");
  EXPECT_TRUE(m.observed.all());
  EXPECT_EQ(info.processor_type, kC3dProcessorIntel);
  EXPECT_TRUE(info.float_data);
  EXPECT_EQ(info.first_frame, 1);
  EXPECT_EQ(info.data_start_block, 19);
  EXPECT_EQ(info.units, "mm");
  // The first point's x is the first float of the data section, unchanged.
  const std::string raw = ReadAll(testing::Bundled85_02());
  EXPECT_EQ(m.position_mm(0, 0), double(GetF32(raw, 18 * kBlock)));
  EXPECT_EQ(m.position_mm(809, 3 * 40 + 2),
            double(GetF32(raw, 18 * kBlock + (809 * 41 + 40) * 16 + 8)));
}

TEST(C3dReader, BundledCopyEqualsSharedRecording) {
  ExpectSameMotion(MustRead(testing::Bundled85_02()), MustRead(SharedData("85_02.c3d")));
}

TEST(C3dReader, ReadsHdmWithItsThreeJunkChannels) {
  streaming::Motion m = MustRead(SharedData("HDM_mm_01-02_03_120.c3d"));
  EXPECT_EQ(m.frame_count(), 3990);
  EXPECT_EQ(m.rate_hz, 120.0);
  ASSERT_EQ(m.marker_count(), 44);
  EXPECT_EQ(m.labels[0], "*0");
  EXPECT_EQ(m.labels[1], "*1");
  EXPECT_EQ(m.labels[2], "*2");
  EXPECT_EQ(m.labels[3], "meinard:LFHD");
  EXPECT_TRUE(m.observed.all());
}

TEST(C3dReader, Reads03RollingWithQtmZeroGaps) {
  C3dFileInfo info;
  streaming::Motion m = MustRead(SharedData("03_rolling.c3d"), &info);
  EXPECT_EQ(m.frame_count(), 2305);
  EXPECT_EQ(m.rate_hz, 175.0);
  ASSERT_EQ(m.marker_count(), 68);
  EXPECT_EQ(m.labels.front(), "LRFHD");
  EXPECT_EQ(m.labels.back(), "LL_HME");
  EXPECT_EQ(info.first_frame, 1368);
  const streaming::GapReport r = streaming::ComputeGapReport(m.observed);
  EXPECT_EQ(r.marker_frames, 2305 * 68);
  EXPECT_EQ(r.missing_marker_frames, 35965);
  EXPECT_NEAR(r.missing_fraction(), 0.23, 0.005);
  EXPECT_EQ(r.gap_count, 215);
  EXPECT_EQ(r.gap_lengths[r.gap_lengths.size() / 2], 108);
  EXPECT_EQ(r.gap_lengths.front(), 1);
  EXPECT_EQ(r.gap_lengths.back(), 1895);
  EXPECT_EQ(r.max_missing_in_one_frame, 30);
  // Missing points are stored as 0 under a false mask.
  for (int f = 0; f < m.frame_count(); ++f) {
    for (int k = 0; k < m.marker_count(); ++k) {
      if (!m.observed(f, k)) {
        ASSERT_EQ(m.position_mm.row(f).segment(3 * k, 3).norm(), 0.0);
      }
    }
  }
}

TEST(C3dReader, NegativeResidualMeansMissingEvenWithCoordinates) {
  std::string bytes = Written85_02();
  auto info = ReadC3dInfoFromBytes(AsBytes(bytes), "x.c3d");
  ASSERT_TRUE(info.ok());
  const size_t point = (info->data_start_block - 1) * kBlock + (5 * 41 + 7) * 16;
  ASSERT_NE(GetF32(bytes, point), 0.0f);
  PutF32(&bytes, point + 12, -1.0f);
  auto m = ReadC3dFromBytes(AsBytes(bytes), "x.c3d");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_FALSE(m->observed(5, 7));
  EXPECT_EQ(m->position_mm(5, 21), 0.0);
  EXPECT_EQ((!m->observed).count(), 1);
}

TEST(C3dWriter, WriteThenReadIsBitIdenticalOnAllRecordings) {
  for (const char* file : {"85_02.c3d", "HDM_mm_01-02_03_120.c3d", "03_rolling.c3d"}) {
    SCOPED_TRACE(file);
    const streaming::Motion original = MustRead(SharedData(file));
    const std::string path = TempPath(std::string("copy_") + file);
    ASSERT_TRUE(WriteC3dFile(path, original).ok());
    ExpectSameMotion(original, MustRead(path));
  }
}

TEST(C3dWriter, HeaderAgreesWithParameters) {
  const streaming::Motion original = MustRead(SharedData("03_rolling.c3d"));
  auto bytes = WriteC3dToBytes(original, "out.c3d");
  ASSERT_TRUE(bytes.ok());
  const std::string& b = *bytes;
  EXPECT_EQ(b.size() % kBlock, 0u);
  auto info = ReadC3dInfoFromBytes(AsBytes(b), "out.c3d");
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_EQ(info->processor_type, 84);
  EXPECT_EQ(static_cast<uint8_t>(b[1]), 0x50);
  EXPECT_EQ(GetU16(b, 2), 68);
  EXPECT_EQ(GetU16(b, 4), 0);
  EXPECT_EQ(GetU16(b, 6), 1);
  EXPECT_EQ(GetU16(b, 8), 2305);
  EXPECT_LT(GetF32(b, 12), 0.0f);
  EXPECT_EQ(GetF32(b, 20), 175.0f);
  EXPECT_EQ(GetU16(b, 2 * 8), info->data_start_block);
  EXPECT_EQ(info->data_start_block, 2 + info->parameter_blocks);
  auto u16 = [&](const C3dParameter& p) { return GetU16(b, p.data_offset); };
  auto f32 = [&](const C3dParameter& p) { return GetF32(b, p.data_offset); };
  EXPECT_EQ(u16(Param(*info, "POINT", "USED")), 68);
  EXPECT_EQ(u16(Param(*info, "POINT", "FRAMES")), 2305);
  EXPECT_EQ(u16(Param(*info, "POINT", "DATA_START")), info->data_start_block);
  EXPECT_EQ(f32(Param(*info, "POINT", "SCALE")), -1.0f);
  EXPECT_EQ(f32(Param(*info, "POINT", "RATE")), 175.0f);
  EXPECT_EQ(u16(Param(*info, "ANALOG", "USED")), 0);
  const C3dParameter& units = Param(*info, "POINT", "UNITS");
  EXPECT_EQ(b.substr(units.data_offset, units.data_size), "mm");
  const C3dParameter& labels = Param(*info, "POINT", "LABELS");
  ASSERT_EQ(labels.dimensions.size(), 2u);
  EXPECT_EQ(labels.dimensions[1], 68);
  EXPECT_NE(info->Find("POINT", "DESCRIPTIONS"), nullptr);
  // Every missing point is (0,0,0) with residual -1, every observed one residual 0.
  const size_t data = (info->data_start_block - 1) * kBlock;
  for (int f = 0; f < original.frame_count(); ++f) {
    for (int m = 0; m < 68; ++m) {
      const size_t p = data + (size_t(f) * 68 + m) * 16;
      if (original.observed(f, m)) {
        ASSERT_EQ(GetF32(b, p + 12), 0.0f);
      } else {
        ASSERT_EQ(GetF32(b, p + 12), -1.0f);
        ASSERT_EQ(GetF32(b, p), 0.0f);
        ASSERT_EQ(GetF32(b, p + 4), 0.0f);
        ASSERT_EQ(GetF32(b, p + 8), 0.0f);
      }
    }
  }
}

TEST(C3dWriter, MoreThan255PointsUseLabels2AndRoundTrip) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> coord(-2000.0f, 2000.0f);
  streaming::Motion m;
  m.rate_hz = 100.0;
  m.Resize(6, 300);
  for (int k = 0; k < 300; ++k) m.labels[k] = "subject:marker_" + std::to_string(k);
  for (int f = 0; f < 6; ++f) {
    for (int k = 0; k < 300; ++k) {
      if ((f * 300 + k) % 7 == 0) continue;
      m.observed(f, k) = true;
      for (int c = 0; c < 3; ++c) m.position_mm(f, 3 * k + c) = coord(rng);
    }
  }
  auto bytes = WriteC3dToBytes(m, "many.c3d");
  ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
  auto info = ReadC3dInfoFromBytes(AsBytes(*bytes), "many.c3d");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(Param(*info, "POINT", "LABELS").dimensions[1], 255);
  EXPECT_EQ(Param(*info, "POINT", "LABELS2").dimensions[1], 45);
  auto back = ReadC3dFromBytes(AsBytes(*bytes), "many.c3d");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ExpectSameMotion(m, *back);
}

TEST(C3dWriter, RejectsWhatC3dCannotHold) {
  streaming::Motion m;
  m.rate_hz = 120;
  m.Resize(2, 1);
  m.labels[0] = std::string(256, 'a');
  auto r = WriteC3dToBytes(m, "long.c3d");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  m.labels[0] = "a";
  m.rate_hz = 0;
  EXPECT_FALSE(WriteC3dToBytes(m, "norate.c3d").ok());
  m.rate_hz = 120;
  m.observed(0, 0) = true;
  m.position_mm(0, 0) = std::nan("");
  EXPECT_FALSE(WriteC3dToBytes(m, "nan.c3d").ok());
  streaming::Motion empty;
  empty.rate_hz = 120;
  empty.Resize(0, 3);
  EXPECT_FALSE(WriteC3dToBytes(empty, "empty.c3d").ok());
}

// Rewrites mend's float file as integer data (positive POINT:SCALE, int16
// words), the format of older capture systems.
TEST(C3dReader, ReadsIntegerFormat) {
  const std::string floats = Written85_02();
  auto info = ReadC3dInfoFromBytes(AsBytes(floats), "f.c3d");
  ASSERT_TRUE(info.ok());
  auto original = ReadC3dFromBytes(AsBytes(floats), "f.c3d");
  ASSERT_TRUE(original.ok());
  const float scale = static_cast<float>(original->position_mm.cwiseAbs().maxCoeff() / 30000.0);
  std::string ints = floats.substr(0, (info->data_start_block - 1) * kBlock);
  PutF32(&ints, 12, scale);
  PutF32(&ints, Param(*info, "POINT", "SCALE").data_offset, scale);
  const size_t data = ints.size();
  ints.resize(data + 810 * 41 * 8, '\0');
  for (int f = 0; f < 810; ++f) {
    for (int k = 0; k < 41; ++k) {
      const size_t p = data + (size_t(f) * 41 + k) * 8;
      for (int c = 0; c < 3; ++c) {
        const long v = std::lround(original->position_mm(f, 3 * k + c) / scale);
        PutU16(&ints, p + 2 * c, static_cast<uint16_t>(static_cast<int16_t>(v)));
      }
      PutU16(&ints, p + 6, (f == 3 && k == 4) ? 0xFFFF : 0);  // one invalid point
    }
  }
  auto m = ReadC3dFromBytes(AsBytes(ints), "int.c3d");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->frame_count(), 810);
  EXPECT_EQ(m->labels, original->labels);
  EXPECT_FALSE(m->observed(3, 4));
  EXPECT_EQ((!m->observed).count(), 1);
  double worst = 0;
  for (int f = 0; f < 810; ++f) {
    for (int k = 0; k < 41; ++k) {
      if (!m->observed(f, k)) continue;
      for (int c = 0; c < 3; ++c) {
        worst = std::max(worst, std::abs(m->position_mm(f, 3 * k + c) -
                                         original->position_mm(f, 3 * k + c)));
      }
    }
  }
  EXPECT_LE(worst, 0.5 * scale * 1.001);
}

// Adds two analog channels (one sample per frame) after the points of every
// frame; the reader must step over them.
TEST(C3dReader, SkipsAnalogSamples) {
  const std::string plain = Written85_02();
  auto info = ReadC3dInfoFromBytes(AsBytes(plain), "p.c3d");
  ASSERT_TRUE(info.ok());
  std::string with = plain.substr(0, (info->data_start_block - 1) * kBlock);
  PutU16(&with, 4, 2);  // header: analog words per frame
  ASSERT_EQ(GetU16(with, 18), 1);  // one sample per frame
  PutU16(&with, Param(*info, "ANALOG", "USED").data_offset, 2);
  const size_t frame_bytes = 41 * 16;
  for (int f = 0; f < 810; ++f) {
    with += plain.substr((info->data_start_block - 1) * kBlock + f * frame_bytes, frame_bytes);
    std::string analog(8, '\0');
    PutF32(&analog, 0, -1.0f);  // analog values that would read as a residual if misaligned
    PutF32(&analog, 4, 12345.0f);
    with += analog;
  }
  auto a = ReadC3dFromBytes(AsBytes(plain), "p.c3d");
  auto b = ReadC3dFromBytes(AsBytes(with), "a.c3d");
  ASSERT_TRUE(a.ok());
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  ExpectSameMotion(*a, *b);
  // The header and ANALOG:USED must agree.
  PutU16(&with, 4, 3);
  auto c = ReadC3dFromBytes(AsBytes(with), "a.c3d");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("analog"), std::string::npos) << c.status().message();
}

TEST(C3dReader, ConvertsMetresToMillimetres) {
  std::string bytes = Written85_02();
  auto info = ReadC3dInfoFromBytes(AsBytes(bytes), "mm.c3d");
  ASSERT_TRUE(info.ok());
  const C3dParameter& units = Param(*info, "POINT", "UNITS");
  bytes[units.data_offset] = 'm';
  bytes[units.data_offset + 1] = ' ';
  auto mm = ReadC3dFromBytes(AsBytes(Written85_02()), "mm.c3d");
  auto m = ReadC3dFromBytes(AsBytes(bytes), "m.c3d");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_TRUE(m->position_mm.isApprox(1000.0 * mm->position_mm));
}

// --- corrupt and unsupported files: every one is a clear error -------------

TEST(C3dReader, ZeroLengthFileIsAnError) {
  ExpectError("", "zero.c3d", StatusCode::kCorrupt, "empty file");
}

TEST(C3dReader, TruncatedHeaderIsAnError) {
  ExpectError(ReadAll(testing::Bundled85_02()).substr(0, 300), "short.c3d", StatusCode::kCorrupt,
              "truncated");
}

TEST(C3dReader, TruncatedDataIsAnError) {
  const std::string bytes = ReadAll(testing::Bundled85_02());
  ExpectError(bytes.substr(0, bytes.size() / 2), "half.c3d", StatusCode::kCorrupt,
              "data section is truncated");
}

TEST(C3dReader, WrongHeaderKeyIsAnError) {
  std::string bytes = ReadAll(testing::Bundled85_02());
  bytes[1] = 0x51;
  ExpectError(bytes, "key.c3d", StatusCode::kCorrupt, "header byte 2 is 0x51");
}

TEST(C3dReader, ParameterSectionPastTheEndIsAnError) {
  std::string bytes = ReadAll(testing::Bundled85_02());
  bytes[0] = static_cast<char>(250);  // the file has 1056 blocks; block 250 exists...
  bytes.resize(100 * kBlock);         // ...but not in a 100-block file
  ExpectError(bytes, "params.c3d", StatusCode::kCorrupt, "parameter section points past the end");
}

TEST(C3dReader, ParameterRunningPastItsSectionIsAnError) {
  std::string bytes = ReadAll(testing::Bundled85_02());
  auto info = ReadC3dInfoFromBytes(AsBytes(bytes), "x.c3d");
  ASSERT_TRUE(info.ok());
  const C3dParameter& d = Param(*info, "POINT", "DESCRIPTIONS");
  ASSERT_EQ(d.dimensions.size(), 2u);
  bytes[d.data_offset - 2] = static_cast<char>(255);  // 255 x 41 chars: past the section
  ExpectError(bytes, "dims.c3d", StatusCode::kCorrupt, "runs past the end of the parameter section");
}

TEST(C3dReader, DataShorterThanDeclaredIsAnError) {
  std::string bytes = ReadAll(testing::Bundled85_02());
  auto info = ReadC3dInfoFromBytes(AsBytes(bytes), "x.c3d");
  ASSERT_TRUE(info.ok());
  PutU16(&bytes, 8, 900);  // last frame
  PutU16(&bytes, Param(*info, "POINT", "FRAMES").data_offset, 900);
  PutU16(&bytes, Param(*info, "TRIAL", "ACTUAL_END_FIELD").data_offset, 900);
  ExpectError(bytes, "frames.c3d", StatusCode::kCorrupt, "900 frames x 41 points need");
}

TEST(C3dReader, DataStartPastTheEndIsAnError) {
  std::string bytes = ReadAll(testing::Bundled85_02());
  auto info = ReadC3dInfoFromBytes(AsBytes(bytes), "x.c3d");
  ASSERT_TRUE(info.ok());
  PutU16(&bytes, 16, 5000);
  PutU16(&bytes, Param(*info, "POINT", "DATA_START").data_offset, 5000);
  ExpectError(bytes, "start.c3d", StatusCode::kCorrupt, "data section points past the end");
}

TEST(C3dReader, HeaderDisagreeingWithParametersIsAnError) {
  std::string bytes = ReadAll(testing::Bundled85_02());
  PutU16(&bytes, 2, 40);
  ExpectError(bytes, "used.c3d", StatusCode::kCorrupt, "POINT:USED");
}

TEST(C3dReader, AbsurdRateIsAnError) {
  std::string bytes = ReadAll(testing::Bundled85_02());
  auto info = ReadC3dInfoFromBytes(AsBytes(bytes), "x.c3d");
  ASSERT_TRUE(info.ok());
  PutF32(&bytes, Param(*info, "POINT", "RATE").data_offset, -120.0f);
  ExpectError(bytes, "rate.c3d", StatusCode::kCorrupt, "not plausible");
  PutF32(&bytes, Param(*info, "POINT", "RATE").data_offset, std::nanf(""));
  ExpectError(bytes, "rate.c3d", StatusCode::kCorrupt, "not plausible");
}

TEST(C3dReader, LastFrameBeforeFirstIsAnError) {
  std::string bytes = ReadAll(testing::Bundled85_02());
  PutU16(&bytes, 6, 1000);
  ExpectError(bytes, "order.c3d", StatusCode::kCorrupt, "before first frame");
}

TEST(C3dReader, NonIntelProcessorIsUnsupported) {
  std::string bytes = ReadAll(testing::Bundled85_02());
  bytes[kBlock + 3] = 85;
  ExpectError(bytes, "dec.c3d", StatusCode::kInvalidArgument, "unsupported processor type 85 (DEC)");
  bytes[kBlock + 3] = 86;
  ExpectError(bytes, "mips.c3d", StatusCode::kInvalidArgument,
              "unsupported processor type 86 (MIPS)");
  bytes[kBlock + 3] = 0;
  ExpectError(bytes, "zero.c3d", StatusCode::kCorrupt, "processor type 0");
}

TEST(C3dReader, BadParameterTypeIsAnError) {
  std::string bytes = ReadAll(testing::Bundled85_02());
  auto info = ReadC3dInfoFromBytes(AsBytes(bytes), "x.c3d");
  ASSERT_TRUE(info.ok());
  const C3dParameter& p = Param(*info, "POINT", "USED");
  ASSERT_TRUE(p.dimensions.empty());
  bytes[p.data_offset - 2] = 3;  // type byte, before the dimension count
  ExpectError(bytes, "type.c3d", StatusCode::kCorrupt, "type 3");
}

TEST(C3dReader, MissingFileIsNotFound) {
  auto m = ReadC3dFile(TempPath("does_not_exist.c3d"));
  ASSERT_FALSE(m.ok());
  EXPECT_EQ(m.status().code(), StatusCode::kNotFound);
}

// A valid copy of a recording cut to its first `frames` frames (header,
// POINT:FRAMES and TRIAL:ACTUAL_END_FIELD patched), small enough to read
// thousands of times.
std::string FirstFrames(const std::string& original, int frames) {
  auto info = ReadC3dInfoFromBytes(AsBytes(original), "x.c3d");
  EXPECT_TRUE(info.ok());
  if (!info.ok()) return {};
  const size_t frame_bytes = size_t(info->point_count) * 16;
  std::string out = original.substr(0, (info->data_start_block - 1) * kBlock + frames * frame_bytes);
  PutU16(&out, 8, static_cast<uint16_t>(info->first_frame + frames - 1));
  if (const C3dParameter* p = info->Find("POINT", "FRAMES")) {
    PutU16(&out, p->data_offset, static_cast<uint16_t>(frames));
  }
  if (const C3dParameter* p = info->Find("TRIAL", "ACTUAL_END_FIELD")) {
    PutU16(&out, p->data_offset, static_cast<uint16_t>(info->first_frame + frames - 1));
  }
  return out;
}

// Seeded mutations of the header, parameter section and first data bytes
// of real recordings, and truncations at many lengths: each read must return
// (ok or an error) without reading outside the buffer (the sanitizer build
// checks that).
TEST(C3dReader, SurvivesMutatedAndTruncatedInput) {
  std::mt19937 rng(12345);
  int errors = 0, oks = 0;
  for (const char* file : {"85_02.c3d", "HDM_mm_01-02_03_120.c3d", "03_rolling.c3d"}) {
    const std::string small = FirstFrames(ReadAll(SharedData(file)), 10);
    auto base = ReadC3dFromBytes(AsBytes(small), file);
    ASSERT_TRUE(base.ok()) << base.status().ToString();
    ASSERT_EQ(base->frame_count(), 10);
    std::uniform_int_distribution<size_t> where(0, small.size() - 1);
    std::uniform_int_distribution<int> value(0, 255);
    for (int trial = 0; trial < 1500; ++trial) {
      std::string bytes = small;
      const int flips = 1 + trial % 4;
      for (int i = 0; i < flips; ++i) bytes[where(rng)] = static_cast<char>(value(rng));
      auto m = ReadC3dFromBytes(AsBytes(bytes), file);
      if (m.ok()) {
        ++oks;
        EXPECT_EQ(m->marker_count(), static_cast<int>(m->position_mm.cols() / 3));
      } else {
        ++errors;
        EXPECT_NE(m.status().message().find(file), std::string::npos);
      }
    }
    for (size_t n = 0; n < small.size(); n += 29) {
      auto m = ReadC3dFromBytes(AsBytes(small.substr(0, n)), file);
      EXPECT_FALSE(m.ok()) << n;
    }
  }
  EXPECT_GT(errors, 0);
  EXPECT_GT(oks, 0);
}

}  // namespace
}  // namespace mend::client
