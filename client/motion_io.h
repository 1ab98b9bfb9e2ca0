// Reading and writing a Motion in whichever format a file name asks for,
// and dropping the unlabelled channels some capture software leaves in.
//
//   .c3d  client/c3d.h    binary, float32 positions
//   .trc  client/trc.h    OpenSim text format
//   .csv  client/csv.h    frame,time,<label>_x,<label>_y,<label>_z,...
// The extension is matched case-insensitively; any other is InvalidArgument.
// Errors are the format's own (see its header), each naming the file.
#ifndef MEND_CLIENT_MOTION_IO_H_
#define MEND_CLIENT_MOTION_IO_H_

#include <string>
#include <string_view>
#include <vector>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::client {

enum class MotionFormat { kC3d, kTrc, kCsv };
const char* MotionFormatName(MotionFormat format);  // "c3d", "trc", "csv"

// The format for `path` by its extension.
Result<MotionFormat> MotionFormatForPath(std::string_view path);

Result<streaming::Motion> ReadMotion(const std::string& path);
Status WriteMotion(const std::string& path, const streaming::Motion& motion);

// Vicon (and the HDM05 files) name trajectories that were never labelled
// "*0", "*1", ...: their positions belong to no fixed marker and are junk for
// completion. A label is unlabelled when it starts with '*'.
bool IsUnlabelledChannel(std::string_view label);

// Removes every unlabelled channel from `motion` (positions, mask, labels),
// keeps the other markers in order, drops skeleton bones that touch a
// removed channel and renumbers the rest. Returns the removed labels, in
// order. Cost: one copy of the kept columns.
std::vector<std::string> DropUnlabelledChannels(streaming::Motion* motion);

}  // namespace mend::client

#endif  // MEND_CLIENT_MOTION_IO_H_
