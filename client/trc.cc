#include "client/trc.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "client/format_util.h"

namespace mend::client {
namespace {

constexpr double kMaxRateHz = 1e6;
// Below this (a frame every 11.6 days) no recording is plausible, and the
// writer's Time column (frame / rate) could overflow.
constexpr double kMinRateHz = 1e-6;

std::string Lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  return out;
}

bool IsBlank(std::string_view line) { return TrimWhitespace(line).empty(); }

}  // namespace

Result<streaming::Motion> ReadTrcFromString(std::string_view text, std::string_view name) {
  const std::string who(name);
  auto corrupt = [&](size_t line, const std::string& what) {
    return Status::Corrupt(who + ":" + std::to_string(line) + ": " + what);
  };
  if (text.empty()) return Status::Corrupt(who + ": empty file: not a TRC file");
  const std::vector<std::string_view> lines = SplitLines(text);
  if (lines.empty() || TrimWhitespace(lines[0]).rfind("PathFileType", 0) != 0) {
    return corrupt(1, "does not start with PathFileType: not a TRC file");
  }
  if (lines.size() < 5) return corrupt(lines.size(), "TRC header is incomplete (needs 5 lines)");

  // Line 2 names the values of line 3.
  const auto keys = SplitCells(lines[1], '\t');
  const auto values = SplitCells(lines[2], '\t');
  std::map<std::string, std::string_view> header;
  for (size_t i = 0; i < keys.size(); ++i) {
    const std::string_view k = TrimWhitespace(keys[i]);
    if (k.empty()) continue;
    header[std::string(k)] = i < values.size() ? TrimWhitespace(values[i]) : std::string_view();
  }
  auto field = [&](const char* key) -> std::optional<std::string_view> {
    auto it = header.find(key);
    if (it == header.end() || it->second.empty()) return std::nullopt;
    return it->second;
  };
  for (const char* required : {"DataRate", "NumFrames", "NumMarkers", "Units"}) {
    if (!field(required)) return corrupt(3, std::string("header has no ") + required + " value");
  }
  double rate_hz = 0;
  if (!ParseDoubleCell(*field("DataRate"), &rate_hz) || !std::isfinite(rate_hz) ||
      rate_hz < kMinRateHz || rate_hz > kMaxRateHz) {
    return corrupt(3, "DataRate '" + std::string(*field("DataRate")) + "' is not a plausible rate");
  }
  long long declared_frames = 0, declared_markers = 0;
  if (!ParseIntCell(*field("NumFrames"), &declared_frames) || declared_frames < 0) {
    return corrupt(3, "NumFrames '" + std::string(*field("NumFrames")) + "' is not a count");
  }
  if (!ParseIntCell(*field("NumMarkers"), &declared_markers) || declared_markers < 0) {
    return corrupt(3, "NumMarkers '" + std::string(*field("NumMarkers")) + "' is not a count");
  }
  const std::string units = Lower(*field("Units"));
  double unit_factor = 1.0;
  if (units == "mm") {
    unit_factor = 1.0;
  } else if (units == "cm") {
    unit_factor = 10.0;
  } else if (units == "m") {
    unit_factor = 1000.0;
  } else {
    return Status::InvalidArgument(who + ":3: Units '" + std::string(*field("Units")) +
                                   "' is not supported (mm, cm or m)");
  }

  // Line 4: Frame# Time name <tab> <tab> name ...
  const auto name_cells = SplitCells(lines[3], '\t');
  std::vector<std::string> labels;
  for (size_t i = 2; i < name_cells.size(); ++i) {
    const std::string_view n = TrimWhitespace(name_cells[i]);
    if (!n.empty()) labels.emplace_back(n);
  }
  if (static_cast<long long>(labels.size()) != declared_markers) {
    return corrupt(4, "names line has " + std::to_string(labels.size()) +
                          " marker names but NumMarkers is " + std::to_string(declared_markers));
  }
  const int markers = static_cast<int>(labels.size());
  if (markers > 0 && lines[4].find("X1") == std::string_view::npos) {
    return corrupt(5, "expected the coordinate names line (X1 Y1 Z1 ...)");
  }

  // Data rows follow line 5 (X1 Y1 Z1 ...), blank lines aside.
  std::vector<size_t> rows;
  for (size_t i = 5; i < lines.size(); ++i) {
    if (!IsBlank(lines[i])) rows.push_back(i);
  }
  if (static_cast<long long>(rows.size()) != declared_frames) {
    return Status::Corrupt(who + ": NumFrames is " + std::to_string(declared_frames) +
                           " but the file has " + std::to_string(rows.size()) + " data rows" +
                           (static_cast<long long>(rows.size()) < declared_frames
                                ? " (truncated?)"
                                : ""));
  }
  streaming::Motion motion;
  motion.rate_hz = rate_hz;
  motion.Resize(static_cast<int>(rows.size()), markers);
  motion.labels = std::move(labels);
  for (size_t r = 0; r < rows.size(); ++r) {
    const size_t line_no = rows[r] + 1;
    const auto cells = SplitCells(lines[rows[r]], '\t');
    long long frame_number = 0;
    if (!ParseIntCell(cells[0], &frame_number)) {
      return corrupt(line_no, "Frame# '" + std::string(TrimWhitespace(cells[0])) +
                                  "' is not an integer");
    }
    double time = 0;
    if (cells.size() < 2 || !ParseDoubleCell(cells[1], &time) || !std::isfinite(time)) {
      return corrupt(line_no, "Time is missing or not a number");
    }
    const size_t expected = 2 + 3 * size_t(markers);
    for (size_t c = expected; c < cells.size(); ++c) {
      if (!IsBlank(cells[c])) {
        return corrupt(line_no, "row has " + std::to_string(cells.size()) + " cells, " +
                                    std::to_string(markers) + " markers need " +
                                    std::to_string(expected));
      }
    }
    for (int m = 0; m < markers; ++m) {
      double xyz[3];
      bool present = true;
      for (int k = 0; k < 3; ++k) {
        const size_t c = 2 + 3 * size_t(m) + size_t(k);
        if (c >= cells.size() || IsBlank(cells[c])) {
          present = false;
          continue;
        }
        if (!ParseDoubleCell(cells[c], &xyz[k])) {
          return corrupt(line_no, "column " + std::to_string(c + 1) + " ('" +
                                      std::string(TrimWhitespace(cells[c])) +
                                      "') is not a number");
        }
        if (std::isnan(xyz[k])) {
          present = false;
        } else if (!std::isfinite(xyz[k])) {
          return corrupt(line_no, "column " + std::to_string(c + 1) + " is infinite");
        }
      }
      if (!present) continue;
      for (int k = 0; k < 3; ++k) {
        // A finite value in m or cm can overflow in mm.
        if (!std::isfinite(xyz[k] * unit_factor)) {
          return corrupt(line_no, "column " + std::to_string(2 + 3 * m + k + 1) +
                                      " is too large to hold in millimetres");
        }
      }
      motion.observed(static_cast<int>(r), m) = true;
      for (int k = 0; k < 3; ++k) {
        motion.position_mm(static_cast<int>(r), 3 * m + k) = xyz[k] * unit_factor;
      }
    }
  }
  return motion;
}

Result<streaming::Motion> ReadTrcFile(const std::string& path) {
  auto text = ReadFileToString(path);
  if (!text.ok()) return text.status();
  return ReadTrcFromString(*text, BaseName(path));
}

Result<std::string> WriteTrcToString(const streaming::Motion& motion, std::string_view name) {
  const std::string who(name);
  if (Status s = CheckMotionShape(motion, name); !s.ok()) return s;
  if (motion.rate_hz <= 0) {
    return Status::InvalidArgument(who + ": rate_hz is 0: TRC needs a positive DataRate");
  }
  if (!std::isfinite(double(std::max(motion.frame_count() - 1, 0)) / motion.rate_hz)) {
    return Status::InvalidArgument(who + ": rate_hz " + FormatExact(motion.rate_hz) +
                                   " is too small: the Time column would overflow");
  }
  for (size_t i = 0; i < motion.labels.size(); ++i) {
    const std::string& l = motion.labels[i];
    if (TrimWhitespace(l).empty() || l.find_first_of("\t\r\n") != std::string::npos) {
      return Status::InvalidArgument(who + ": label " + std::to_string(i + 1) + " ('" + l +
                                     "') is empty or holds a tab or line break");
    }
  }
  const int frames = motion.frame_count();
  const int markers = motion.marker_count();
  const std::string rate = FormatExact(motion.rate_hz);
  std::string out;
  out.reserve(size_t(frames) * (size_t(markers) * 3 * 12 + 16) + 256);
  out += "PathFileType\t4\t(X/Y/Z)\t" + BaseName(name) + "\n";
  out += "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame"
         "\tOrigNumFrames\n";
  out += rate + "\t" + rate + "\t" + std::to_string(frames) + "\t" + std::to_string(markers) +
         "\tmm\t" + rate + "\t1\t" + std::to_string(frames) + "\n";
  out += "Frame#\tTime";
  for (const auto& l : motion.labels) out += "\t" + l + "\t\t";
  out += "\n\t";
  for (int m = 1; m <= markers; ++m) {
    const std::string n = std::to_string(m);
    out += "\tX" + n + "\tY" + n + "\tZ" + n;
  }
  out += "\n\n";
  for (int f = 0; f < frames; ++f) {
    out += std::to_string(f + 1);
    out += '\t';
    out += FormatExact(double(f) / motion.rate_hz);
    for (int m = 0; m < markers; ++m) {
      if (!motion.observed(f, m)) {
        out += "\t\t\t";
        continue;
      }
      for (int k = 0; k < 3; ++k) {
        out += '\t';
        out += FormatExact(motion.position_mm(f, 3 * m + k));
      }
    }
    out += '\n';
  }
  return out;
}

Status WriteTrcFile(const std::string& path, const streaming::Motion& motion) {
  auto text = WriteTrcToString(motion, BaseName(path));
  if (!text.ok()) return text.status();
  return WriteStringToFile(path, *text);
}

}  // namespace mend::client
