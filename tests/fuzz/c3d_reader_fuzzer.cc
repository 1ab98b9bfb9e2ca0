// libFuzzer target: client/c3d.h ReadC3dFromBytes on arbitrary bytes.
//
// Invariants beyond "no crash, no out-of-bounds read":
//   - a failure is a non-OK Status naming the file;
//   - a success is a consistent Motion (fuzz_check.h CheckMotionShape) with at
//     least one frame and one marker and a positive rate, and the header-only
//     reader agrees with it (points, frames, every parameter inside the file);
//   - writing it back and reading the result gives the same recording, with
//     positions narrowed to float32 (the writer's format) and points that
//     narrow to (0,0,0) read as missing (the QTM rule); writing that again
//     gives the same bytes (the writer is canonical).
#include <cfloat>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "client/c3d.h"
#include "fuzz_check.h"

namespace {

using mend::client::C3dFileInfo;
using mend::streaming::Motion;

constexpr char kName[] = "fuzz.c3d";

std::span<const uint8_t> Bytes(const std::string& s) {
  return {reinterpret_cast<const uint8_t*>(s.data()), s.size()};
}

// The writer's view of `m`: float32 positions, (0,0,0) missing, rate as float.
Motion AsWritten(const Motion& m) {
  Motion w = m;
  w.rate_hz = static_cast<double>(static_cast<float>(m.rate_hz));
  for (long f = 0; f < m.position_mm.rows(); ++f) {
    for (long k = 0; k < m.observed.cols(); ++k) {
      if (!m.observed(f, k)) continue;
      bool all_zero = true;
      for (int c = 0; c < 3; ++c) {
        const float v = static_cast<float>(m.position_mm(f, 3 * k + c));
        w.position_mm(f, 3 * k + c) = static_cast<double>(v);
        all_zero = all_zero && v == 0.0f;
      }
      if (all_zero) {
        w.observed(f, k) = false;
        w.position_mm.block<1, 3>(f, 3 * k).setZero();
      }
    }
  }
  return w;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::span<const uint8_t> bytes(data, size);
  C3dFileInfo info;
  mend::Result<Motion> read = mend::client::ReadC3dFromBytes(bytes, kName, &info);
  mend::Result<C3dFileInfo> header = mend::client::ReadC3dInfoFromBytes(bytes, kName);
  if (!header.ok()) mend::fuzz::CheckFailure(header.status(), kName);
  if (!read.ok()) {
    mend::fuzz::CheckFailure(read.status(), kName);
    return 0;
  }
  const Motion& m = *read;
  mend::fuzz::CheckMotionShape(m, "read");
  MEND_FUZZ_CHECK(m.frame_count() > 0 && m.marker_count() > 0,
                  std::to_string(m.frame_count()) + " frames, " +
                      std::to_string(m.marker_count()) + " markers");
  MEND_FUZZ_CHECK(m.rate_hz > 0.0, "rate " + std::to_string(m.rate_hz));
  MEND_FUZZ_CHECK(m.skeleton.empty(), "C3D has no skeleton");
  for (const std::string& label : m.labels) {
    MEND_FUZZ_CHECK(!label.empty(), "empty label (should be P<n>)");
    MEND_FUZZ_CHECK(label.back() != ' ' && label.back() != '\0', "untrimmed label '" + label + "'");
  }
  MEND_FUZZ_CHECK(header.ok(), "the full read succeeded but the header read failed: " +
                                   header.status().message());
  MEND_FUZZ_CHECK(info.point_count == m.marker_count() && info.frame_count == m.frame_count(),
                  "info says " + std::to_string(info.point_count) + " points x " +
                      std::to_string(info.frame_count) + " frames");
  MEND_FUZZ_CHECK(header->point_count == info.point_count &&
                      header->frame_count == info.frame_count &&
                      header->parameters.size() == info.parameters.size(),
                  "header-only read disagrees with the full read");
  for (const mend::client::C3dParameter& p : info.parameters) {
    MEND_FUZZ_CHECK(p.data_offset <= size && p.data_size <= size - p.data_offset,
                    "parameter " + p.group + ":" + p.name + " data outside the file");
  }

  // Round trip through the writer.
  bool writable = m.marker_count() <= 65535 && m.rate_hz <= FLT_MAX;
  for (const std::string& label : m.labels) writable = writable && label.size() <= 255;
  for (long i = 0; writable && i < m.position_mm.size(); ++i) {
    writable = std::abs(m.position_mm.data()[i]) <= double(FLT_MAX);
  }
  mend::Result<std::string> written = mend::client::WriteC3dToBytes(m, kName);
  if (!written.ok()) {
    // Only limits of the format may refuse a motion the reader produced (e.g.
    // labels that need more than 255 parameter blocks).
    const std::string& why = written.status().message();
    MEND_FUZZ_CHECK(!writable || why.find("parameter blocks") != std::string::npos ||
                        why.find("too many markers") != std::string::npos,
                    "writer refused a readable motion: " + why);
    return 0;
  }
  MEND_FUZZ_CHECK(writable, "writer accepted an unwritable motion");
  C3dFileInfo info2;
  mend::Result<Motion> again = mend::client::ReadC3dFromBytes(Bytes(*written), kName, &info2);
  MEND_FUZZ_CHECK(again.ok(), "written C3D does not read back: " + again.status().message());
  mend::fuzz::CheckSameMotion(AsWritten(m), *again, "C3D write/read");
  mend::Result<std::string> rewritten = mend::client::WriteC3dToBytes(*again, kName);
  MEND_FUZZ_CHECK(rewritten.ok() && *rewritten == *written, "C3D writer is not canonical");
  return 0;
}
