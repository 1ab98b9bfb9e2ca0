#include "client/format_util.h"

#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>

namespace mend::client {
namespace {

struct FileCloser {
  void operator()(std::FILE* f) const {
    if (f) std::fclose(f);
  }
};
using FilePtr = std::unique_ptr<std::FILE, FileCloser>;

std::string ErrnoText(int e) { return std::strerror(e); }

}  // namespace

Result<std::string> ReadFileToString(const std::string& path) {
  errno = 0;
  FilePtr f(std::fopen(path.c_str(), "rb"));
  if (!f) {
    const int e = errno;
    if (e == ENOENT) return Status::NotFound(path + ": no such file");
    return Status::IoError(path + ": cannot open: " + ErrnoText(e));
  }
  std::string data;
  char buffer[1 << 16];
  for (;;) {
    const size_t n = std::fread(buffer, 1, sizeof(buffer), f.get());
    data.append(buffer, n);
    if (n < sizeof(buffer)) {
      if (std::ferror(f.get())) {
        const int e = errno;
        // Reading a directory opens fine on Linux and fails here with EISDIR.
        return Status::IoError(path + ": read failed: " + ErrnoText(e ? e : EIO));
      }
      break;
    }
  }
  return data;
}

Status WriteStringToFile(const std::string& path, std::string_view data) {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    errno = 0;
    FilePtr f(std::fopen(tmp.c_str(), "wb"));
    if (!f) return Status::IoError(path + ": cannot create: " + ErrnoText(errno));
    if (!data.empty() && std::fwrite(data.data(), 1, data.size(), f.get()) != data.size()) {
      const int e = errno;
      f.reset();
      std::remove(tmp.c_str());
      return Status::IoError(path + ": write failed: " + ErrnoText(e ? e : EIO));
    }
    if (std::fflush(f.get()) != 0) {
      const int e = errno;
      f.reset();
      std::remove(tmp.c_str());
      return Status::IoError(path + ": write failed: " + ErrnoText(e));
    }
    if (std::fclose(f.release()) != 0) {
      const int e = errno;
      std::remove(tmp.c_str());
      return Status::IoError(path + ": close failed: " + ErrnoText(e));
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    std::remove(tmp.c_str());
    return Status::IoError(path + ": cannot replace: " + ErrnoText(e));
  }
  return Status::Ok();
}

std::string BaseName(std::string_view path) {
  const size_t slash = path.find_last_of('/');
  return std::string(slash == std::string_view::npos ? path : path.substr(slash + 1));
}

std::string FormatExact(double value) {
  char buffer[64];
  auto [end, ec] = std::to_chars(buffer, buffer + sizeof(buffer), value);
  if (ec != std::errc()) return "nan";  // cannot happen with 64 bytes
  return std::string(buffer, end);
}

std::string_view TrimWhitespace(std::string_view s) {
  auto is_space = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; };
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

bool ParseDoubleCell(std::string_view cell, double* out) {
  cell = TrimWhitespace(cell);
  if (!cell.empty() && cell.front() == '+') cell.remove_prefix(1);
  if (cell.empty()) return false;
  if (cell == "nan" || cell == "NaN" || cell == "NAN" || cell == "-nan" || cell == "-NaN") {
    *out = std::nan("");
    return true;
  }
  double v = 0.0;
  auto [ptr, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
  // A value too large for a double is an error, not infinity: it is garbage.
  if (ec != std::errc() || ptr != cell.data() + cell.size()) return false;
  *out = v;
  return true;
}

bool ParseIntCell(std::string_view cell, long long* out) {
  cell = TrimWhitespace(cell);
  if (!cell.empty() && cell.front() == '+') cell.remove_prefix(1);
  if (cell.empty()) return false;
  long long v = 0;
  auto [ptr, ec] = std::from_chars(cell.data(), cell.data() + cell.size(), v);
  if (ec != std::errc() || ptr != cell.data() + cell.size()) return false;
  *out = v;
  return true;
}

std::vector<std::string_view> SplitLines(std::string_view text) {
  if (text.size() >= 3 && static_cast<unsigned char>(text[0]) == 0xEF &&
      static_cast<unsigned char>(text[1]) == 0xBB && static_cast<unsigned char>(text[2]) == 0xBF) {
    text.remove_prefix(3);
  }
  std::vector<std::string_view> lines;
  size_t start = 0;
  while (start < text.size()) {
    size_t nl = text.find('\n', start);
    if (nl == std::string_view::npos) nl = text.size();
    std::string_view line = text.substr(start, nl - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    lines.push_back(line);
    start = nl + 1;
  }
  return lines;
}

std::vector<std::string_view> SplitCells(std::string_view line, char sep) {
  std::vector<std::string_view> cells;
  size_t start = 0;
  for (;;) {
    const size_t p = line.find(sep, start);
    if (p == std::string_view::npos) {
      cells.push_back(line.substr(start));
      return cells;
    }
    cells.push_back(line.substr(start, p - start));
    start = p + 1;
  }
}

Status CheckMotionShape(const streaming::Motion& motion, std::string_view name) {
  const std::string who(name);
  const long long markers = static_cast<long long>(motion.labels.size());
  const long long frames = motion.position_mm.rows();
  if (motion.position_mm.cols() != 3 * markers) {
    return Status::InvalidArgument(who + ": position_mm has " +
                                   std::to_string(motion.position_mm.cols()) + " columns but " +
                                   std::to_string(markers) + " labels need " +
                                   std::to_string(3 * markers));
  }
  if (motion.observed.rows() != frames || motion.observed.cols() != markers) {
    return Status::InvalidArgument(
        who + ": observed mask is " + std::to_string(motion.observed.rows()) + " x " +
        std::to_string(motion.observed.cols()) + " but the motion has " + std::to_string(frames) +
        " frames and " + std::to_string(markers) + " markers");
  }
  if (!std::isfinite(motion.rate_hz) || motion.rate_hz < 0) {
    return Status::InvalidArgument(who + ": rate_hz " + FormatExact(motion.rate_hz) +
                                   " is not a finite, non-negative rate");
  }
  for (long long f = 0; f < frames; ++f) {
    for (long long m = 0; m < markers; ++m) {
      if (!motion.observed(f, m)) continue;
      for (int k = 0; k < 3; ++k) {
        if (!std::isfinite(motion.position_mm(f, 3 * m + k))) {
          return Status::InvalidArgument(who + ": marker '" + motion.labels[m] + "' at frame " +
                                         std::to_string(f) +
                                         " is marked observed but its position is not finite");
        }
      }
    }
  }
  return Status::Ok();
}

}  // namespace mend::client
