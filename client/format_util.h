// Helpers shared by the file-format readers and writers (C3D, TRC, CSV, QTM
// label lists): whole-file I/O, exact number formatting and parsing, and the
// shape check every writer runs on a Motion before writing it.
//
// Not a public API of the client library: the formats' own headers are.
#ifndef MEND_CLIENT_FORMAT_UTIL_H_
#define MEND_CLIENT_FORMAT_UTIL_H_

#include <string>
#include <string_view>
#include <vector>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::client {

// The whole file as bytes. NotFound if it does not exist, IoError for any
// other refusal (a directory, no permission, a read error). Messages name
// the path.
Result<std::string> ReadFileToString(const std::string& path);

// Writes `data` to `path` atomically: into a temporary file next to it, then
// renamed over it, so a reader never sees half a file and a failed write
// leaves any previous file in place. IoError names the path and the reason.
Status WriteStringToFile(const std::string& path, std::string_view data);

// The file name without its directories, for messages ("85_02.c3d").
std::string BaseName(std::string_view path);

// Shortest decimal text that reads back as exactly the same double
// (std::to_chars), so any value, float32-valued or not, round trips bit for
// bit through TRC and CSV. "1234.5", "0.10000000149011612".
std::string FormatExact(double value);

// Parses a whole cell as a double: optional surrounding spaces, an optional
// leading '+', "nan"/"NaN" allowed (returned as NaN, the caller decides).
// Returns false for an empty or malformed cell.
bool ParseDoubleCell(std::string_view cell, double* out);
// Parses a whole cell as a base-10 integer (surrounding spaces allowed).
bool ParseIntCell(std::string_view cell, long long* out);

// Splits text into lines, accepting "\n" and "\r\n"; a UTF-8 byte-order mark
// at the start is dropped. The views point into `text`.
std::vector<std::string_view> SplitLines(std::string_view text);
// Splits one line at every `sep` (no quoting). "a,,b" -> {"a", "", "b"}.
std::vector<std::string_view> SplitCells(std::string_view line, char sep);
// Removes leading and trailing spaces, tabs, carriage returns and newlines.
std::string_view TrimWhitespace(std::string_view s);

// Checks that a Motion is self-consistent before it is written: position_mm
// is frames x (3 * labels), observed is frames x labels, observed positions
// are finite, rate_hz is finite and >= 0. `name` prefixes the message
// ("out.c3d: position_mm has 120 columns but 41 labels need 123").
Status CheckMotionShape(const streaming::Motion& motion, std::string_view name);

}  // namespace mend::client

#endif  // MEND_CLIENT_FORMAT_UTIL_H_
