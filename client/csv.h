// mend's CSV marker format, read and written as a Motion.
//
// Exactly this shape, comma separated, no quoting:
//   frame,time,<label>_x,<label>_y,<label>_z,...
//   0,0,12.5,-3,1002.25,...
//   1,0.008333333333333333,,,,...        <- empty cells: a missing marker
// One row per frame; `frame` counts from the first row's number up by 1;
// `time` is seconds, frame / rate when written by mend. Positions are in
// millimetres. A marker is observed only when all three coordinates are
// present ("nan" also reads as missing).
//
// Reading: the rate is recovered from the time column as
//   (rows - 1) / (time_last - time_first), rounded to 9 significant digits,
// and every row's time must lie within 1% of a frame period of the evenly
// spaced grid; with fewer than 2 rows the rate is 0 (unknown). Errors
// (Status naming the file and line): a header not of the shape above, a row
// with a different number of cells, a non-numeric or infinite cell, frame
// numbers that are not consecutive, an uneven or non-increasing time column,
// a time step so small that the rate is not a finite number, or so large
// that the rate is below 1e-6 Hz.
// The reader never reads past its input (a fuzzing target).
//
// Writing: numbers in the shortest form that reads back as the same double
// (std::to_chars), so float32 positions from a C3D, and any other double,
// round trip bit for bit; the rate needs to be positive and large enough
// that no time overflows (InvalidArgument otherwise). Labels that are
// empty or contain ',', '"' or a line break are InvalidArgument.
// Cost: linear in the text; writing builds the text in memory.
#ifndef MEND_CLIENT_CSV_H_
#define MEND_CLIENT_CSV_H_

#include <string>
#include <string_view>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::client {

// `name` is the file name used in messages.
Result<streaming::Motion> ReadCsvFromString(std::string_view text, std::string_view name);
Result<streaming::Motion> ReadCsvFile(const std::string& path);

Result<std::string> WriteCsvToString(const streaming::Motion& motion, std::string_view name);
Status WriteCsvFile(const std::string& path, const streaming::Motion& motion);

}  // namespace mend::client

#endif  // MEND_CLIENT_CSV_H_
