#include "client/csv.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "client/format_util.h"

namespace mend::client {
namespace {

constexpr double kTimeTolerancePeriods = 0.01;
// Below this (a frame every 11.6 days) no recording is plausible, and writing
// the time column (frame / rate) could overflow.
constexpr double kMinRateHz = 1e-6;

bool EndsWith(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

double RoundSignificant(double v, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*g", digits, v);
  return std::strtod(buffer, nullptr);
}

}  // namespace

Result<streaming::Motion> ReadCsvFromString(std::string_view text, std::string_view name) {
  const std::string who(name);
  auto corrupt = [&](size_t line, const std::string& what) {
    return Status::Corrupt(who + ":" + std::to_string(line) + ": " + what);
  };
  if (text.empty()) return Status::Corrupt(who + ": empty file: no CSV header");
  const std::vector<std::string_view> lines = SplitLines(text);
  if (lines.empty()) return Status::Corrupt(who + ": empty file: no CSV header");
  const auto head = SplitCells(lines[0], ',');
  if (head.size() < 2 || TrimWhitespace(head[0]) != "frame" || TrimWhitespace(head[1]) != "time") {
    return corrupt(1, "header must start with 'frame,time'");
  }
  if ((head.size() - 2) % 3 != 0) {
    return corrupt(1, "header has " + std::to_string(head.size() - 2) +
                          " coordinate columns, not a multiple of 3");
  }
  const int markers = static_cast<int>((head.size() - 2) / 3);
  std::vector<std::string> labels;
  labels.reserve(size_t(markers));
  for (int m = 0; m < markers; ++m) {
    const std::string_view x = TrimWhitespace(head[2 + 3 * size_t(m)]);
    const std::string_view y = TrimWhitespace(head[3 + 3 * size_t(m)]);
    const std::string_view z = TrimWhitespace(head[4 + 3 * size_t(m)]);
    const std::string_view label = x.substr(0, x.size() >= 2 ? x.size() - 2 : 0);
    if (!EndsWith(x, "_x") || label.empty() || y.size() != x.size() || z.size() != x.size() ||
        y.substr(0, label.size()) != label || z.substr(0, label.size()) != label ||
        !EndsWith(y, "_y") || !EndsWith(z, "_z")) {
      return corrupt(1, "columns " + std::to_string(3 + 3 * m) + ".." + std::to_string(5 + 3 * m) +
                            " ('" + std::string(x) + "', '" + std::string(y) + "', '" +
                            std::string(z) + "') are not <label>_x,<label>_y,<label>_z");
    }
    labels.emplace_back(label);
  }

  std::vector<size_t> rows;
  for (size_t i = 1; i < lines.size(); ++i) {
    if (!TrimWhitespace(lines[i]).empty()) rows.push_back(i);
  }
  streaming::Motion motion;
  motion.Resize(static_cast<int>(rows.size()), markers);
  motion.labels = std::move(labels);
  std::vector<double> times(rows.size());
  long long first_frame = 0;
  const size_t expected = 2 + 3 * size_t(markers);
  for (size_t r = 0; r < rows.size(); ++r) {
    const size_t line_no = rows[r] + 1;
    const auto cells = SplitCells(lines[rows[r]], ',');
    if (cells.size() != expected) {
      return corrupt(line_no, "row has " + std::to_string(cells.size()) +
                                  " cells but the header has " + std::to_string(expected));
    }
    long long frame = 0;
    if (!ParseIntCell(cells[0], &frame)) {
      return corrupt(line_no, "frame '" + std::string(TrimWhitespace(cells[0])) +
                                  "' is not an integer");
    }
    if (r == 0) {
      first_frame = frame;
    } else if (frame < first_frame ||
               static_cast<unsigned long long>(frame) - static_cast<unsigned long long>(first_frame) !=
                   r) {
      // first_frame + r may not be representable (hence the unsigned
      // difference); first_frame + (r - 1), the previous row's frame, is.
      return corrupt(line_no, "frame " + std::to_string(frame) + " follows frame " +
                                  std::to_string(first_frame + static_cast<long long>(r - 1)) +
                                  ": frames must be consecutive");
    }
    if (!ParseDoubleCell(cells[1], &times[r]) || !std::isfinite(times[r])) {
      return corrupt(line_no, "time '" + std::string(TrimWhitespace(cells[1])) +
                                  "' is not a finite number");
    }
    for (int m = 0; m < markers; ++m) {
      double xyz[3];
      bool present = true;
      for (int k = 0; k < 3; ++k) {
        const std::string_view cell = cells[2 + 3 * size_t(m) + size_t(k)];
        if (TrimWhitespace(cell).empty()) {
          present = false;
          continue;
        }
        if (!ParseDoubleCell(cell, &xyz[k])) {
          return corrupt(line_no, "column " + std::to_string(3 + 3 * m + k) + " ('" +
                                      std::string(TrimWhitespace(cell)) + "') is not a number");
        }
        if (std::isnan(xyz[k])) {
          present = false;
        } else if (!std::isfinite(xyz[k])) {
          return corrupt(line_no, "column " + std::to_string(3 + 3 * m + k) + " is infinite");
        }
      }
      if (!present) continue;
      motion.observed(static_cast<int>(r), m) = true;
      for (int k = 0; k < 3; ++k) motion.position_mm(static_cast<int>(r), 3 * m + k) = xyz[k];
    }
  }

  if (rows.size() >= 2) {
    const double span_s = times.back() - times.front();
    const double period_s = span_s / double(rows.size() - 1);
    if (!(period_s > 0) || !std::isfinite(period_s)) {
      return corrupt(rows.back() + 1, "time does not increase from the first row to the last");
    }
    for (size_t r = 0; r < rows.size(); ++r) {
      const double grid = times.front() + double(r) * period_s;
      if (std::abs(times[r] - grid) > kTimeTolerancePeriods * period_s) {
        return corrupt(rows[r] + 1, "time " + FormatExact(times[r]) +
                                        " is off the evenly spaced grid (period " +
                                        FormatExact(period_s) + " s)");
      }
    }
    motion.rate_hz = RoundSignificant(1.0 / period_s, 9);
    if (!std::isfinite(motion.rate_hz) || motion.rate_hz <= 0) {
      return corrupt(rows[1] + 1, "time step " + FormatExact(period_s) +
                                      " s is too small: the frame rate would be " +
                                      FormatExact(motion.rate_hz) + " Hz");
    }
    if (motion.rate_hz < kMinRateHz) {
      return corrupt(rows[1] + 1, "time step " + FormatExact(period_s) +
                                      " s is too large: a frame rate of " +
                                      FormatExact(motion.rate_hz) + " Hz is not plausible");
    }
  }
  return motion;
}

Result<streaming::Motion> ReadCsvFile(const std::string& path) {
  auto text = ReadFileToString(path);
  if (!text.ok()) return text.status();
  return ReadCsvFromString(*text, BaseName(path));
}

Result<std::string> WriteCsvToString(const streaming::Motion& motion, std::string_view name) {
  const std::string who(name);
  if (Status s = CheckMotionShape(motion, name); !s.ok()) return s;
  if (motion.rate_hz <= 0) {
    return Status::InvalidArgument(who + ": rate_hz is 0: the CSV time column needs a rate");
  }
  if (!std::isfinite(double(std::max(motion.frame_count() - 1, 0)) / motion.rate_hz)) {
    return Status::InvalidArgument(who + ": rate_hz " + FormatExact(motion.rate_hz) +
                                   " is too small: the time column would overflow");
  }
  for (size_t i = 0; i < motion.labels.size(); ++i) {
    const std::string& l = motion.labels[i];
    if (TrimWhitespace(l).size() != l.size() || l.empty() ||
        l.find_first_of(",\"\r\n") != std::string::npos) {
      return Status::InvalidArgument(who + ": label " + std::to_string(i + 1) + " ('" + l +
                                     "') is empty, has surrounding spaces, or holds a comma, "
                                     "quote or line break");
    }
  }
  const int frames = motion.frame_count();
  const int markers = motion.marker_count();
  std::string out;
  out.reserve(size_t(frames) * (size_t(markers) * 3 * 12 + 16) + 64 * size_t(markers));
  out += "frame,time";
  for (const auto& l : motion.labels) out += "," + l + "_x," + l + "_y," + l + "_z";
  out += '\n';
  for (int f = 0; f < frames; ++f) {
    out += std::to_string(f);
    out += ',';
    out += FormatExact(double(f) / motion.rate_hz);
    for (int m = 0; m < markers; ++m) {
      if (!motion.observed(f, m)) {
        out += ",,,";
        continue;
      }
      for (int k = 0; k < 3; ++k) {
        out += ',';
        out += FormatExact(motion.position_mm(f, 3 * m + k));
      }
    }
    out += '\n';
  }
  return out;
}

Status WriteCsvFile(const std::string& path, const streaming::Motion& motion) {
  auto text = WriteCsvToString(motion, BaseName(path));
  if (!text.ok()) return text.status();
  return WriteStringToFile(path, *text);
}

}  // namespace mend::client
