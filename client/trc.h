// TRC marker files (the OpenSim / Motion Analysis text format), read and
// written as a Motion.
//
// Shape (tab separated):
//   PathFileType  4  (X/Y/Z)  <file name>
//   DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
//   120  120  810  41  mm  120  1  810
//   Frame#  Time  <marker 1>  <tab>  <tab>  <marker 2> ...
//           X1  Y1  Z1  X2  Y2  Z2 ...
//   <an optional blank line>
//   1  0  x y z  x y z ...
// A missing marker has empty cells (or NaN); trailing missing cells of a row
// may be left out. The header line 2 is read by column name, so columns may
// come in any order; DataRate, NumFrames, NumMarkers and Units are required.
// Units "mm", "cm" or "m" are converted to millimetres. A marker is observed
// only when all three of its coordinates are present.
//
// Errors (Status naming the file and the line): a missing or malformed
// header, NumMarkers disagreeing with the names line, a row with more cells
// than markers, an unparsable or infinite number (also one that becomes
// infinite when converted to mm), fewer or more rows than NumFrames, an
// unsupported unit, a DataRate outside 1e-6 .. 1e6 Hz. The reader never reads past its input and
// allocates only in proportion to it (a fuzzing target).
//
// Writing: the shape above with Units mm and Frame# from 1, Time = (frame -
// 1) / rate; numbers in the shortest form that reads back as the same double
// (so float32 values from a C3D round trip bit for bit); missing markers as
// empty cells. Labels containing tabs or line breaks, and a rate so small
// that a Time would overflow, are InvalidArgument.
// Cost: linear in the text; writing builds the text in memory.
#ifndef MEND_CLIENT_TRC_H_
#define MEND_CLIENT_TRC_H_

#include <string>
#include <string_view>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::client {

// `name` is the file name used in messages.
Result<streaming::Motion> ReadTrcFromString(std::string_view text, std::string_view name);
Result<streaming::Motion> ReadTrcFile(const std::string& path);

// `name` is written on the PathFileType line and used in messages.
Result<std::string> WriteTrcToString(const streaming::Motion& motion, std::string_view name);
Status WriteTrcFile(const std::string& path, const streaming::Motion& motion);

}  // namespace mend::client

#endif  // MEND_CLIENT_TRC_H_
