// C3D marker files: read the 3D point data of a C3D file into a Motion, and
// write a Motion as a C3D file that mend and other C3D readers accept.
//
// Reading
//   Supported: Intel processor type (parameter block byte 4 = 84), point data
//   in floating-point format (negative POINT:SCALE) or integer format
//   (positive scale: each int16 word times the scale). Analog samples that
//   follow the points of every frame are skipped. DEC (85) and MIPS (86)
//   files are refused with an "unsupported processor type" error.
//   What is taken from where:
//     points      header word 2, must equal POINT:USED when present
//     frames      header words 4..5 (last - first + 1); when the header is
//                 saturated at 65535, POINT:LONG_FRAMES, a float POINT:FRAMES
//                 or TRIAL:ACTUAL_START/END_FIELD give the real count; an
//                 int16 POINT:FRAMES that disagrees with the header is an error
//     data start  POINT:DATA_START when present (must equal header word 9)
//     scale       POINT:SCALE when present, else header words 7..8; the two
//                 must agree in sign (the sign chooses the data format)
//     rate        POINT:RATE when present, else header words 11..12
//     analog      header word 3 words per frame; when ANALOG:USED is present
//                 it must agree with USED x samples per frame
//     labels      POINT:LABELS, then POINT:LABELS2, LABELS3, ... (files with
//                 more than 255 points), trailing spaces and NULs trimmed;
//                 a point without a label is named "P<n>" (1-based)
//     units       POINT:UNITS "mm" (or absent), "cm" or "m": converted to mm
//   A point is missing when its residual word is negative (the C3D rule) or
//   its position is exactly (0,0,0) (how Qualisys QTM exports gaps), or a
//   coordinate is not finite. Missing positions are stored as 0 and false in
//   the mask.
//   Every inconsistency (truncated file, wrong header key, a parameter
//   section or data section past the end of the file, fewer data bytes than
//   frames x points need, absurd counts or rates) is a Status naming the file
//   and what is wrong; a file without 3D points (analog only) is
//   InvalidArgument. The reader never returns part of a recording and never
//   reads outside the buffer it is given (it is a fuzzing target).
//   Cost: one pass over the bytes; memory is the Motion (frames x 3 markers
//   doubles) plus the file when reading from disk.
//
// Writing
//   Intel, floating point, POINT:SCALE = -1, no analog channels. Header words
//   and parameters agree: POINT:USED, SCALE, RATE, FRAMES, DATA_START, LABELS
//   (+LABELS2... beyond 255 points), DESCRIPTIONS, UNITS "mm"; ANALOG:USED 0;
//   TRIAL:ACTUAL_START_FIELD/END_FIELD; MANUFACTURER. Observed points carry
//   residual 0 (camera mask 0); missing points are (0,0,0) with residual -1.
//   Positions are stored as float32: a Motion read from a float C3D writes
//   back bit for bit. An observed point at exactly (0,0,0) reads back as
//   missing (the QTM rule above). Labels longer than 255 bytes, more than
//   65535 markers, no frames or no markers, a rate of 0, or non-finite
//   observed positions are InvalidArgument. Labels with trailing spaces lose
//   them.
#ifndef MEND_CLIENT_C3D_H_
#define MEND_CLIENT_C3D_H_

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::client {

// Processor types of parameter block byte 4.
inline constexpr int kC3dProcessorIntel = 84;
inline constexpr int kC3dProcessorDec = 85;
inline constexpr int kC3dProcessorMips = 86;

// One parameter of the parameter section, as found in the file.
struct C3dParameter {
  std::string group;        // upper-cased group name ("POINT")
  std::string name;         // upper-cased parameter name ("LABELS")
  int type = 0;             // -1 char, 1 byte, 2 int16, 4 float
  std::vector<int> dimensions;
  size_t data_offset = 0;   // byte offset of the first data byte in the file
  size_t data_size = 0;     // bytes: |type| x product of dimensions
};

// What a C3D file says about itself besides its point data.
struct C3dFileInfo {
  int processor_type = 0;        // 84 Intel
  int parameter_block = 0;       // 1-based block of the parameter section
  int parameter_blocks = 0;      // as declared in the parameter header (byte 3)
  int data_start_block = 0;      // 1-based block of the point data
  int point_count = 0;
  int first_frame = 0;           // as numbered by the capture system
  int frame_count = 0;
  double point_scale = 0.0;      // POINT:SCALE; negative = float data
  bool float_data = false;
  double rate_hz = 0.0;
  int analog_words_per_frame = 0;  // analog channels x samples per frame
  std::string units;             // POINT:UNITS as written ("mm"), "" if absent
  std::vector<C3dParameter> parameters;  // in file order
  // The parameter `group:name` (case-insensitive), or nullptr.
  const C3dParameter* Find(std::string_view group, std::string_view name) const;
};

// Header and parameter section only (no point data is decoded). `name` is the
// file name used in messages.
Result<C3dFileInfo> ReadC3dInfoFromBytes(std::span<const uint8_t> bytes, std::string_view name);

// The whole recording. When `info` is not null it receives the header and
// parameters as well.
Result<streaming::Motion> ReadC3dFromBytes(std::span<const uint8_t> bytes, std::string_view name,
                                           C3dFileInfo* info = nullptr);
Result<streaming::Motion> ReadC3dFile(const std::string& path, C3dFileInfo* info = nullptr);

// Encodes `motion` as C3D bytes (see "Writing" above); `name` is for messages.
Result<std::string> WriteC3dToBytes(const streaming::Motion& motion, std::string_view name);
Status WriteC3dFile(const std::string& path, const streaming::Motion& motion);

}  // namespace mend::client

#endif  // MEND_CLIENT_C3D_H_
