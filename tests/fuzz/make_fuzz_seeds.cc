// Writes the seed corpora of the fuzzers in tests/fuzz/ from the real
// recordings, so fuzzing starts from well-formed inputs of every format:
//
//   make_fuzz_seeds OUT_DIR SOURCE_ROOT [SHARED_DATA_DIR]
//
// For each recording (SOURCE_ROOT/data/85_02.c3d, and 03_rolling.c3d and
// HDM_mm_01-02_03_120.c3d from SHARED_DATA_DIR when present), a few frames
// with some markers made missing become:
//   OUT_DIR/c3d_reader/   the recording as written by mend (float), the same
//                         converted to integer data (positive POINT:SCALE),
//                         and the original file cut to a few frames (its own
//                         parameter section, header and POINT:FRAMES patched);
//   OUT_DIR/trc_reader/   TRC as written by mend, and a variant in cm;
//   OUT_DIR/csv_reader/   CSV as written by mend;
//   OUT_DIR/ingest_decoder/  encoded description, frames (with residuals, a
//                         NaN-free gap) and end-of-stream messages;
//   OUT_DIR/qtm_labels_reader/  the QTM label list(s) and a small 0-based one.
// Inputs are kept to a few KB each (libFuzzer works best on small inputs).
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "client/c3d.h"
#include "client/csv.h"
#include "client/format_util.h"
#include "client/qtm_labels.h"
#include "client/trc.h"
#include "proto/codec.h"

namespace {

namespace fs = std::filesystem;
using mend::streaming::Motion;

constexpr int kSeedFrames = 4;

int Fail(const std::string& what) {
  std::fprintf(stderr, "make_fuzz_seeds: %s\n", what.c_str());
  return 1;
}

bool Put(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  return mend::client::WriteStringToFile((dir / name).string(), bytes).ok();
}

std::span<const uint8_t> Span(const std::string& s) {
  return {reinterpret_cast<const uint8_t*>(s.data()), s.size()};
}

void SetU16(std::string* s, size_t at, uint16_t v) {
  (*s)[at] = static_cast<char>(v & 0xFF);
  (*s)[at + 1] = static_cast<char>(v >> 8);
}
void SetF32(std::string* s, size_t at, float v) {
  const uint32_t u = std::bit_cast<uint32_t>(v);
  for (int i = 0; i < 4; ++i) (*s)[at + size_t(i)] = static_cast<char>((u >> (8 * i)) & 0xFF);
}
float GetF32(const std::string& s, size_t at) {
  uint32_t u = 0;
  for (int i = 0; i < 4; ++i) u |= uint32_t(uint8_t(s[at + size_t(i)])) << (8 * i);
  return std::bit_cast<float>(u);
}

// The first frames of `m` with a few markers made missing (a gap, a frame
// with half the markers gone) so every writer emits missing cells too.
Motion Excerpt(const Motion& m, int frames, int max_markers) {
  const int f = std::min(frames, m.frame_count());
  const int k = std::min(max_markers, m.marker_count());
  Motion e;
  e.labels.assign(m.labels.begin(), m.labels.begin() + k);
  e.rate_hz = m.rate_hz;
  e.position_mm = m.position_mm.topLeftCorner(f, 3 * k);
  e.observed = m.observed.topLeftCorner(f, k);
  for (int i = 0; i < f; ++i) {
    for (int j = 0; j < k; ++j) {
      if ((i == 1 && j == 0) || (i == 2 && j % 2 == 1)) {
        e.observed(i, j) = false;
      }
      if (!e.observed(i, j)) e.position_mm.block<1, 3>(i, 3 * j).setZero();
    }
  }
  return e;
}

// mend's float C3D converted to integer data: positive scale, int16 words.
mend::Result<std::string> ToInt16C3d(const std::string& float_c3d) {
  auto info = mend::client::ReadC3dInfoFromBytes(Span(float_c3d), "seed.c3d");
  if (!info.ok()) return info.status();
  const mend::client::C3dParameter* scale = info->Find("POINT", "SCALE");
  if (!scale) return mend::Status::Internal("no POINT:SCALE");
  constexpr float kScale = 0.25f;  // 1/4 mm: int16 covers +-8 m
  std::string out = float_c3d;
  SetF32(&out, 12, kScale);
  SetF32(&out, scale->data_offset, kScale);
  const size_t data = size_t(info->data_start_block - 1) * 512;
  const size_t points = size_t(info->point_count) * size_t(info->frame_count);
  out.resize(data);
  for (size_t p = 0; p < points; ++p) {
    const size_t at = data + 16 * p;
    const bool missing = GetF32(float_c3d, at + 12) < 0.0f;
    for (int c = 0; c < 3; ++c) {
      const float v = missing ? 0.0f : GetF32(float_c3d, at + 4 * size_t(c)) / kScale;
      const long w = std::lround(std::clamp(v, -32767.0f, 32767.0f));
      out.push_back(static_cast<char>(w & 0xFF));
      out.push_back(static_cast<char>((w >> 8) & 0xFF));
    }
    const int16_t residual = missing ? -1 : 0;
    out.push_back(static_cast<char>(residual & 0xFF));
    out.push_back(static_cast<char>((residual >> 8) & 0xFF));
  }
  out.resize((out.size() + 511) / 512 * 512, '\0');
  return out;
}

// The original file cut to its first `frames` frames: the header's last frame
// and POINT:FRAMES (and TRIAL:ACTUAL_END_FIELD) patched to agree.
mend::Result<std::string> TruncateC3d(const std::string& original, int frames) {
  auto info = mend::client::ReadC3dInfoFromBytes(Span(original), "seed.c3d");
  if (!info.ok()) return info.status();
  std::string out = original;
  const int last = info->first_frame + frames - 1;
  SetU16(&out, 8, static_cast<uint16_t>(last));
  if (const auto* p = info->Find("POINT", "FRAMES"); p && p->type == 2) {
    SetU16(&out, p->data_offset, static_cast<uint16_t>(frames));
  } else if (p && p->type == 4) {
    SetF32(&out, p->data_offset, static_cast<float>(frames));
  }
  if (const auto* p = info->Find("TRIAL", "ACTUAL_END_FIELD"); p && p->type == 2 &&
                                                                p->data_size >= 4) {
    SetU16(&out, p->data_offset, static_cast<uint16_t>(last & 0xFFFF));
    SetU16(&out, p->data_offset + 2, static_cast<uint16_t>(last >> 16));
  }
  const size_t word = info->float_data ? 4 : 2;
  const size_t frame_bytes =
      (size_t(info->point_count) * 4 + size_t(info->analog_words_per_frame)) * word;
  const size_t end = size_t(info->data_start_block - 1) * 512 + size_t(frames) * frame_bytes;
  out.resize(std::min(original.size(), (end + 511) / 512 * 512));
  auto check = mend::client::ReadC3dFromBytes(Span(out), "seed.c3d");
  if (!check.ok()) return check.status();
  return out;
}

bool IngestSeeds(const fs::path& dir, const std::string& stem, const Motion& m,
                 const std::string& source) {
  mend::streaming::StreamInfo info;
  info.stream_id = stem;
  info.source = source;
  info.labels = m.labels;
  info.rate_hz = m.rate_hz;
  info.skeleton = m.skeleton;
  std::string bytes;
  if (!mend::proto::EncodeDescription(info, 1, &bytes).ok()) return false;
  if (!Put(dir, stem + "_description.pb", bytes)) return false;
  for (int f = 0; f < std::min(3, m.frame_count()); ++f) {
    mend::streaming::Frame frame = m.FrameAt(f);
    if (f == 2) frame.residual_mm = Eigen::VectorXd::Constant(m.marker_count(), 0.75);
    if (!mend::proto::EncodeFrame(stem, 1, frame, 1'700'000'000'000'000'000 + f, &bytes).ok()) {
      return false;
    }
    if (!Put(dir, stem + "_frame" + std::to_string(f) + ".pb", bytes)) return false;
  }
  if (!mend::proto::EncodeEnd(stem, 1, 2, &bytes).ok()) return false;
  return Put(dir, stem + "_end.pb", bytes);
}

constexpr char kSmallLabels[] = R"(<?xml version="1.0" encoding="UTF-8"?>
<!-- a hand-written list: 0-based bones, entities, CDATA, a comment -->
<QTM_Label_List_Ver_1.00>
  <Trajectories>
    <Trajectory><Name>HEAD&amp;TOP</Name><Color R="255" G="0" B="0"/></Trajectory>
    <Trajectory><Name><![CDATA[L<SHO>]]></Name></Trajectory>
    <Trajectory><Name> R&#83;HO </Name></Trajectory>
  </Trajectories>
  <Bones>
    <Bone><Index Low="0" High="1"/></Bone>
    <Bone><Index Low='2' High='0'/></Bone>
  </Bones>
</QTM_Label_List_Ver_1.00>
)";

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) return Fail("usage: make_fuzz_seeds OUT_DIR SOURCE_ROOT [SHARED_DATA_DIR]");
  const fs::path out = argv[1];
  const fs::path root = argv[2];
  const fs::path shared = argc > 3 ? fs::path(argv[3]) : fs::path();

  std::vector<fs::path> recordings = {root / "data" / "85_02.c3d"};
  fs::path labels_xml;
  if (!shared.empty()) {
    for (const char* name : {"03_rolling.c3d", "HDM_mm_01-02_03_120.c3d"}) {
      if (fs::exists(shared / name)) recordings.push_back(shared / name);
    }
    if (fs::exists(shared / "03_rolling_labels.xml")) labels_xml = shared / "03_rolling_labels.xml";
  }

  int written = 0;
  for (const fs::path& path : recordings) {
    const std::string stem = path.stem().string();
    auto original = mend::client::ReadFileToString(path.string());
    if (!original.ok()) return Fail(original.status().message());
    auto full = mend::client::ReadC3dFromBytes(Span(*original), path.filename().string());
    if (!full.ok()) return Fail(full.status().message());
    Motion m = Excerpt(*full, kSeedFrames, 1 << 20);
    if (stem == "03_rolling" && !labels_xml.empty()) {
      auto list = mend::client::ReadQtmLabelsFile(labels_xml.string());
      if (list.ok()) (void)mend::client::AttachSkeleton(*list, &m);
    }

    auto c3d = mend::client::WriteC3dToBytes(m, stem + ".c3d");
    if (!c3d.ok()) return Fail(c3d.status().message());
    auto int16 = ToInt16C3d(*c3d);
    if (!int16.ok()) return Fail(stem + " int16: " + int16.status().message());
    auto cut = TruncateC3d(*original, kSeedFrames);
    if (!cut.ok()) return Fail(stem + " cut: " + cut.status().message());
    // Text formats: fewer markers keep the seeds small.
    const Motion small = Excerpt(*full, kSeedFrames, 12);
    auto trc = mend::client::WriteTrcToString(small, stem + ".trc");
    auto csv = mend::client::WriteCsvToString(small, stem + ".csv");
    if (!trc.ok() || !csv.ok()) return Fail(stem + ": text writers failed");
    std::string trc_cm = *trc;
    if (size_t at = trc_cm.find("\tmm\t"); at != std::string::npos) trc_cm.replace(at, 4, "\tcm\t");

    if (!Put(out / "c3d_reader", stem + "_float.c3d", *c3d) ||
        !Put(out / "c3d_reader", stem + "_int16.c3d", *int16) ||
        !Put(out / "c3d_reader", stem + "_cut.c3d", *cut) ||
        !Put(out / "trc_reader", stem + ".trc", *trc) ||
        !Put(out / "trc_reader", stem + "_cm.trc", trc_cm) ||
        !Put(out / "csv_reader", stem + ".csv", *csv) ||
        !IngestSeeds(out / "ingest_decoder", stem, m, "make_fuzz_seeds " + stem + ".c3d")) {
      return Fail("cannot write seeds under " + out.string());
    }
    written += 10;
  }
  if (!labels_xml.empty()) {
    auto xml = mend::client::ReadFileToString(labels_xml.string());
    if (!xml.ok() || !Put(out / "qtm_labels_reader", labels_xml.filename().string(), *xml)) {
      return Fail("cannot copy " + labels_xml.string());
    }
    ++written;
  }
  if (!Put(out / "qtm_labels_reader", "small_zero_based.xml", kSmallLabels)) {
    return Fail("cannot write the small label list");
  }
  ++written;
  std::printf("make_fuzz_seeds: %d seeds from %zu recordings in %s\n", written, recordings.size(),
              out.string().c_str());
  return 0;
}
