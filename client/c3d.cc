#include "client/c3d.h"

#include <algorithm>
#include <bit>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <optional>

#include "client/format_util.h"
#include "client/version.h"

namespace mend::client {
namespace {

constexpr size_t kBlockBytes = 512;
constexpr uint8_t kHeaderKey = 0x50;
constexpr int kMaxDimensions = 7;       // the C3D specification's limit
constexpr double kMaxRateHz = 1e6;      // beyond any optical capture system
constexpr int kMaxLabelBytes = 255;     // one byte holds a char dimension
constexpr int kMaxPoints = 65535;       // header word 2 is 16 bits
constexpr int kMaxLabelChunks = 99;     // LABELS, LABELS2 ... LABELS99

uint16_t U16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
int16_t I16(const uint8_t* p) { return static_cast<int16_t>(U16(p)); }
float F32(const uint8_t* p) {
  const uint32_t u = uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) |
                     (uint32_t(p[3]) << 24);
  return std::bit_cast<float>(u);
}

std::string Upper(std::string_view s) {
  std::string out(s);
  for (char& c : out) {
    if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  }
  return out;
}

std::string Num(double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%g", v);
  return buffer;
}

const char* ProcessorName(int type) {
  switch (type) {
    case kC3dProcessorIntel: return "Intel";
    case kC3dProcessorDec: return "DEC";
    case kC3dProcessorMips: return "MIPS";
  }
  return "unknown";
}

// A parsed parameter and the bytes it points to.
class ParamView {
 public:
  ParamView(const C3dParameter& p, std::span<const uint8_t> bytes) : p_(p), bytes_(bytes) {}
  size_t count() const { return p_.type == 0 ? 0 : p_.data_size / size_t(std::abs(p_.type)); }
  // The first element as a number; int16 read as unsigned when `unsigned16`.
  std::optional<double> Scalar(bool unsigned16 = false) const {
    if (count() == 0) return std::nullopt;
    const uint8_t* d = bytes_.data() + p_.data_offset;
    switch (p_.type) {
      case 1: return double(d[0]);
      case 2: return unsigned16 ? double(U16(d)) : double(I16(d));
      case 4: return double(F32(d));
      default: return std::nullopt;
    }
  }
  std::optional<uint16_t> U16At(size_t i) const {
    if (p_.type != 2 || i >= count()) return std::nullopt;
    return U16(bytes_.data() + p_.data_offset + 2 * i);
  }
  // A char parameter as strings: dimension 0 is the length of each string,
  // the product of the others the number of strings.
  std::vector<std::string> Strings() const {
    std::vector<std::string> out;
    if (p_.type != -1) return out;
    const char* d = reinterpret_cast<const char*>(bytes_.data() + p_.data_offset);
    if (p_.dimensions.empty()) {
      if (p_.data_size > 0) out.emplace_back(d, p_.data_size);
      return out;
    }
    const size_t width = size_t(p_.dimensions[0]);
    if (width == 0) return out;
    const size_t n = p_.data_size / width;
    out.reserve(n);
    for (size_t i = 0; i < n; ++i) out.emplace_back(d + i * width, width);
    return out;
  }
  const C3dParameter& param() const { return p_; }

 private:
  const C3dParameter& p_;
  std::span<const uint8_t> bytes_;
};

std::string TrimLabel(std::string s) {
  while (!s.empty() && (s.back() == ' ' || s.back() == '\0')) s.pop_back();
  return s;
}

struct Layout {
  C3dFileInfo info;
  size_t data_offset = 0;
  size_t frame_bytes = 0;
  double position_factor = 1.0;  // integer data: |scale|; times the unit conversion
  double unit_factor = 1.0;
  std::vector<std::string> labels;
};

Result<Layout> ParseLayout(std::span<const uint8_t> bytes, std::string_view name) {
  const std::string who(name);
  const size_t size = bytes.size();
  const uint8_t* b = bytes.data();
  auto corrupt = [&](const std::string& what) { return Status::Corrupt(who + ": " + what); };
  const size_t file_blocks = (size + kBlockBytes - 1) / kBlockBytes;

  if (size == 0) return corrupt("empty file (0 bytes): not a C3D file");
  if (size < kBlockBytes) {
    return corrupt("truncated: " + std::to_string(size) +
                   " bytes, shorter than the 512-byte C3D header");
  }
  if (b[1] != kHeaderKey) {
    char hex[8];
    std::snprintf(hex, sizeof(hex), "0x%02x", b[1]);
    return corrupt(std::string("not a C3D file: header byte 2 is ") + hex +
                   ", a C3D header has 0x50");
  }
  Layout layout;
  C3dFileInfo& info = layout.info;
  info.parameter_block = b[0];
  if (info.parameter_block < 2) {
    return corrupt("header says the parameter section starts at block " +
                   std::to_string(info.parameter_block) + ", inside the header");
  }
  const size_t param_offset = size_t(info.parameter_block - 1) * kBlockBytes;
  if (param_offset + 4 > size) {
    return corrupt("parameter section points past the end of the file (block " +
                   std::to_string(info.parameter_block) + " of " + std::to_string(file_blocks) +
                   ")");
  }
  info.processor_type = b[param_offset + 3];
  if (info.processor_type == kC3dProcessorDec || info.processor_type == kC3dProcessorMips) {
    return Status::InvalidArgument(
        who + ": unsupported processor type " + std::to_string(info.processor_type) + " (" +
        ProcessorName(info.processor_type) +
        "): mend reads Intel (84) C3D files; convert the file to Intel format first");
  }
  if (info.processor_type != kC3dProcessorIntel) {
    return corrupt("parameter section has processor type " +
                   std::to_string(info.processor_type) +
                   ", expected 84 (Intel), 85 (DEC) or 86 (MIPS)");
  }
  info.parameter_blocks = b[param_offset + 2];
  size_t param_end = size;
  if (info.parameter_blocks > 0) {
    const size_t declared_end = param_offset + size_t(info.parameter_blocks) * kBlockBytes;
    if (declared_end > size) {
      return corrupt("parameter section (" + std::to_string(info.parameter_blocks) +
                     " blocks from block " + std::to_string(info.parameter_block) +
                     ") runs past the end of the file (" + std::to_string(file_blocks) +
                     " blocks)");
    }
    param_end = declared_end;
  }

  // Groups and parameters. Each entry's offset field points (relative to
  // itself) at the next entry; offsets are positive, so the walk ends.
  std::vector<std::pair<int, C3dParameter>> raw;  // group id, parameter
  std::vector<std::pair<int, std::string>> groups;
  size_t pos = param_offset + 4;
  while (pos + 2 <= param_end) {
    const int name_len = std::abs(int(static_cast<int8_t>(b[pos])));
    const int id = static_cast<int8_t>(b[pos + 1]);
    if (name_len == 0 || id == 0) break;
    const size_t name_at = pos + 2;
    const size_t offset_at = name_at + size_t(name_len);
    if (offset_at + 2 > param_end) {
      return corrupt("parameter entry at byte " + std::to_string(pos) +
                     " runs past the end of the parameter section");
    }
    const std::string entry_name =
        Upper(std::string_view(reinterpret_cast<const char*>(b + name_at), size_t(name_len)));
    const int16_t next = I16(b + offset_at);
    if (id < 0) {
      groups.emplace_back(-id, entry_name);
    } else {
      if (offset_at + 4 > param_end) {
        return corrupt("parameter " + entry_name + " runs past the end of the parameter section");
      }
      C3dParameter p;
      p.name = entry_name;
      p.type = static_cast<int8_t>(b[offset_at + 2]);
      if (p.type != -1 && p.type != 1 && p.type != 2 && p.type != 4) {
        return corrupt("parameter " + entry_name + " has type " + std::to_string(p.type) +
                       ", expected -1, 1, 2 or 4");
      }
      const int dims = b[offset_at + 3];
      if (dims > kMaxDimensions) {
        return corrupt("parameter " + entry_name + " has " + std::to_string(dims) +
                       " dimensions, at most 7 are allowed");
      }
      const size_t dims_at = offset_at + 4;
      if (dims_at + size_t(dims) > param_end) {
        return corrupt("parameter " + entry_name + " runs past the end of the parameter section");
      }
      uint64_t elements = 1;
      for (int d = 0; d < dims; ++d) {
        p.dimensions.push_back(b[dims_at + d]);
        elements *= b[dims_at + d];
      }
      p.data_offset = dims_at + size_t(dims);
      p.data_size = size_t(elements) * size_t(std::abs(p.type));
      if (p.data_offset + p.data_size > param_end) {
        return corrupt("parameter " + entry_name + " (" + std::to_string(p.data_size) +
                       " bytes) runs past the end of the parameter section");
      }
      raw.emplace_back(id, std::move(p));
    }
    if (next == 0) break;
    if (next < 0) {
      return corrupt("parameter entry " + entry_name + " points backwards (offset " +
                     std::to_string(next) + ")");
    }
    const size_t next_pos = offset_at + size_t(next);
    if (next_pos > param_end) {
      return corrupt("parameter entry " + entry_name +
                     " points past the end of the parameter section");
    }
    pos = next_pos;
  }
  for (auto& [id, p] : raw) {
    for (const auto& [gid, gname] : groups) {
      if (gid == id) {
        p.group = gname;
        break;
      }
    }
    info.parameters.push_back(std::move(p));
  }
  auto find = [&](std::string_view g, std::string_view n) -> std::optional<ParamView> {
    const C3dParameter* p = info.Find(g, n);
    if (!p) return std::nullopt;
    return ParamView(*p, bytes);
  };

  // Header words (16-bit little endian, 1-based numbering as in the spec).
  const int header_points = U16(b + 2);
  const int header_analog = U16(b + 4);
  const int first_frame = U16(b + 6);
  const int last_frame = U16(b + 8);
  const double header_scale = F32(b + 12);
  const int header_data_start = U16(b + 16);
  const int header_samples = U16(b + 18);
  const double header_rate = F32(b + 20);

  info.point_count = header_points;
  if (header_points == 0) {
    return Status::InvalidArgument(who + ": the file holds no 3D points (header word 2 is 0)");
  }
  if (auto used = find("POINT", "USED")) {
    auto v = used->Scalar(/*unsigned16=*/true);
    if (!v || *v != double(header_points)) {
      return corrupt("header says " + std::to_string(header_points) +
                     " points but POINT:USED says " + (v ? Num(*v) : std::string("nothing")));
    }
  }

  info.point_scale = header_scale;
  if (auto scale = find("POINT", "SCALE")) {
    auto v = scale->Scalar();
    if (!v) return corrupt("POINT:SCALE has no value");
    if (std::isfinite(header_scale) && header_scale != 0.0 && std::isfinite(*v) && *v != 0.0 &&
        (header_scale < 0) != (*v < 0)) {
      return corrupt("header scale " + Num(header_scale) + " and POINT:SCALE " + Num(*v) +
                     " disagree on floating-point versus integer data");
    }
    info.point_scale = *v;
  }
  if (!std::isfinite(info.point_scale) || info.point_scale == 0.0) {
    return corrupt("POINT:SCALE is " + Num(info.point_scale) +
                   ": cannot tell floating-point from integer data");
  }
  info.float_data = info.point_scale < 0;

  info.rate_hz = header_rate;
  if (auto rate = find("POINT", "RATE")) {
    if (auto v = rate->Scalar()) info.rate_hz = *v;
  }
  if (!std::isfinite(info.rate_hz) || info.rate_hz <= 0 || info.rate_hz > kMaxRateHz) {
    return corrupt("frame rate " + Num(info.rate_hz) + " Hz is not plausible");
  }

  info.data_start_block = header_data_start;
  if (auto ds = find("POINT", "DATA_START")) {
    auto v = ds->Scalar(/*unsigned16=*/true);
    if (!v || *v != double(header_data_start)) {
      return corrupt("header says the data starts at block " + std::to_string(header_data_start) +
                     " but POINT:DATA_START says " + (v ? Num(*v) : std::string("nothing")));
    }
  }
  const int param_last_block = info.parameter_block + std::max(info.parameter_blocks, 1) - 1;
  if (info.data_start_block <= param_last_block) {
    return corrupt("data section (block " + std::to_string(info.data_start_block) +
                   ") starts inside the header or parameter section (blocks 1.." +
                   std::to_string(param_last_block) + ")");
  }
  layout.data_offset = size_t(info.data_start_block - 1) * kBlockBytes;
  if (layout.data_offset > size) {
    return corrupt("data section points past the end of the file (block " +
                   std::to_string(info.data_start_block) + " of " + std::to_string(file_blocks) +
                   ")");
  }

  if (last_frame < first_frame) {
    return corrupt("last frame " + std::to_string(last_frame) + " is before first frame " +
                   std::to_string(first_frame));
  }
  info.first_frame = first_frame;
  long long frames = last_frame - first_frame + 1;
  if (last_frame == 0xFFFF) {
    // The header saturates at 65535; longer files say how long elsewhere.
    std::optional<double> longer;
    auto start = find("TRIAL", "ACTUAL_START_FIELD");
    auto end = find("TRIAL", "ACTUAL_END_FIELD");
    if (start && end && start->U16At(1) && end->U16At(1)) {
      const double s = double(*start->U16At(0)) + 65536.0 * double(*start->U16At(1));
      const double e = double(*end->U16At(0)) + 65536.0 * double(*end->U16At(1));
      if (e >= s) longer = e - s + 1;
    }
    if (!longer) {
      if (auto lf = find("POINT", "LONG_FRAMES")) longer = lf->Scalar();
    }
    if (!longer) {
      if (auto pf = find("POINT", "FRAMES"); pf && pf->param().type == 4) longer = pf->Scalar();
    }
    if (longer) {
      if (!std::isfinite(*longer) || *longer < 1 || *longer > double(INT32_MAX) ||
          *longer != std::floor(*longer)) {
        return corrupt("frame count " + Num(*longer) + " is not plausible");
      }
      if (*longer > double(frames)) frames = static_cast<long long>(*longer);
    }
  } else if (auto pf = find("POINT", "FRAMES"); pf && pf->param().type == 2) {
    auto v = pf->Scalar(/*unsigned16=*/true);
    if (v && *v != double(frames)) {
      return corrupt("header frames " + std::to_string(first_frame) + ".." +
                     std::to_string(last_frame) + " (" + std::to_string(frames) +
                     ") disagree with POINT:FRAMES " + Num(*v));
    }
  }
  info.frame_count = static_cast<int>(frames);

  info.analog_words_per_frame = header_analog;
  if (auto used = find("ANALOG", "USED")) {
    auto channels = used->Scalar(/*unsigned16=*/true);
    if (!channels) return corrupt("ANALOG:USED has no value");
    double samples = header_samples;
    if (samples == 0 && *channels > 0) {
      if (auto ar = find("ANALOG", "RATE")) {
        if (auto v = ar->Scalar(); v && std::isfinite(*v)) samples = std::round(*v / info.rate_hz);
      }
    }
    const double expected = *channels * samples;
    if (expected != double(header_analog)) {
      return corrupt("header says " + std::to_string(header_analog) +
                     " analog words per frame but ANALOG:USED " + Num(*channels) + " x " +
                     Num(samples) + " samples per frame is " + Num(expected));
    }
  }

  if (auto units = find("POINT", "UNITS")) {
    auto s = units->Strings();
    info.units = s.empty() ? std::string() : TrimLabel(s[0]);
  }
  const std::string unit = Upper(info.units);
  if (unit.empty() || unit == "MM") {
    layout.unit_factor = 1.0;
  } else if (unit == "CM") {
    layout.unit_factor = 10.0;
  } else if (unit == "M") {
    layout.unit_factor = 1000.0;
  } else {
    return Status::InvalidArgument(who + ": POINT:UNITS '" + info.units +
                                   "' is not supported (mm, cm or m)");
  }
  layout.position_factor =
      (info.float_data ? 1.0 : std::abs(info.point_scale)) * layout.unit_factor;

  // The data size first: a header promising more points than the file
  // holds must not cost a label per promised point.
  const size_t word = info.float_data ? 4 : 2;
  layout.frame_bytes =
      (size_t(info.point_count) * 4 + size_t(info.analog_words_per_frame)) * word;
  const uint64_t needed = uint64_t(frames) * uint64_t(layout.frame_bytes);
  const uint64_t available = size - layout.data_offset;
  if (needed > available) {
    return corrupt("data section is truncated: " + std::to_string(frames) + " frames x " +
                   std::to_string(info.point_count) + " points" +
                   (info.analog_words_per_frame
                        ? " + " + std::to_string(info.analog_words_per_frame) + " analog words"
                        : std::string()) +
                   " need " + std::to_string(needed) + " bytes from block " +
                   std::to_string(info.data_start_block) + " but the file has " +
                   std::to_string(available));
  }

  // Labels: LABELS holds the first 255, LABELS2, LABELS3 ... the rest.
  for (int chunk = 1; chunk <= kMaxLabelChunks; ++chunk) {
    const std::string pname = chunk == 1 ? "LABELS" : "LABELS" + std::to_string(chunk);
    auto labels = find("POINT", pname);
    if (!labels) break;
    for (auto& s : labels->Strings()) layout.labels.push_back(TrimLabel(std::move(s)));
  }
  layout.labels.resize(std::min<size_t>(layout.labels.size(), size_t(info.point_count)));
  while (int(layout.labels.size()) < info.point_count) layout.labels.emplace_back();
  for (size_t i = 0; i < layout.labels.size(); ++i) {
    if (layout.labels[i].empty()) layout.labels[i] = "P" + std::to_string(i + 1);
  }
  return layout;
}

// --- writing ---------------------------------------------------------------

void PutU16(std::string* out, uint16_t v) {
  out->push_back(static_cast<char>(v & 0xFF));
  out->push_back(static_cast<char>(v >> 8));
}
void PutF32(std::string* out, float f) {
  const uint32_t u = std::bit_cast<uint32_t>(f);
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((u >> (8 * i)) & 0xFF));
}
void SetU16(std::string* out, size_t at, uint16_t v) {
  (*out)[at] = static_cast<char>(v & 0xFF);
  (*out)[at + 1] = static_cast<char>(v >> 8);
}
void SetF32(std::string* out, size_t at, float f) {
  const uint32_t u = std::bit_cast<uint32_t>(f);
  for (int i = 0; i < 4; ++i) (*out)[at + i] = static_cast<char>((u >> (8 * i)) & 0xFF);
}

// Appends groups and parameters; every entry's offset points at the next.
class ParameterWriter {
 public:
  void Group(int id, std::string_view name, std::string_view description) {
    Begin(-id, name);
    Description(description);
    End();
  }
  // Returns where the values start within bytes(), for patching.
  size_t Int16(int group, std::string_view name, std::vector<int> dims,
               const std::vector<uint16_t>& values, std::string_view description = "") {
    Begin(group, name);
    Shape(2, dims);
    const size_t at = out_.size();
    for (uint16_t v : values) PutU16(&out_, v);
    Description(description);
    End();
    return at;
  }
  void Float(int group, std::string_view name, std::vector<int> dims,
             const std::vector<float>& values, std::string_view description = "") {
    Begin(group, name);
    Shape(4, dims);
    for (float v : values) PutF32(&out_, v);
    Description(description);
    End();
  }
  // Strings padded with spaces to `width` (a 2-D array), or one string (1-D)
  // when `one_string`.
  void Chars(int group, std::string_view name, const std::vector<std::string>& values, int width,
             std::string_view description = "", bool one_string = false) {
    Begin(group, name);
    if (one_string) {
      Shape(-1, {width});
    } else {
      Shape(-1, {width, int(values.size())});
    }
    for (const auto& v : values) {
      std::string cell = v.substr(0, size_t(width));
      cell.resize(size_t(width), ' ');
      out_ += cell;
    }
    Description(description);
    End();
  }
  std::string& bytes() { return out_; }

 private:
  void Begin(int id, std::string_view name) {
    out_.push_back(static_cast<char>(name.size()));
    out_.push_back(static_cast<char>(static_cast<int8_t>(id)));
    out_ += name;
    offset_at_ = out_.size();
    PutU16(&out_, 0);
  }
  void Shape(int type, const std::vector<int>& dims) {
    out_.push_back(static_cast<char>(static_cast<int8_t>(type)));
    out_.push_back(static_cast<char>(dims.size()));
    for (int d : dims) out_.push_back(static_cast<char>(static_cast<uint8_t>(d)));
  }
  void Description(std::string_view d) {
    out_.push_back(static_cast<char>(d.size()));
    out_ += d;
  }
  void End() { SetU16(&out_, offset_at_, static_cast<uint16_t>(out_.size() - offset_at_)); }

  std::string out_;
  size_t offset_at_ = 0;
};

enum : int { kGroupPoint = 1, kGroupAnalog = 2, kGroupTrial = 3, kGroupManufacturer = 4 };

}  // namespace

const C3dParameter* C3dFileInfo::Find(std::string_view group, std::string_view name) const {
  const std::string g = Upper(group);
  const std::string n = Upper(name);
  for (const auto& p : parameters) {
    if (p.group == g && p.name == n) return &p;
  }
  return nullptr;
}

Result<C3dFileInfo> ReadC3dInfoFromBytes(std::span<const uint8_t> bytes, std::string_view name) {
  auto layout = ParseLayout(bytes, name);
  if (!layout.ok()) return layout.status();
  return std::move(layout->info);
}

Result<streaming::Motion> ReadC3dFromBytes(std::span<const uint8_t> bytes, std::string_view name,
                                           C3dFileInfo* info) {
  auto parsed = ParseLayout(bytes, name);
  if (!parsed.ok()) return parsed.status();
  Layout& layout = *parsed;
  const int frames = layout.info.frame_count;
  const int points = layout.info.point_count;
  streaming::Motion motion;
  motion.rate_hz = layout.info.rate_hz;
  motion.Resize(frames, points);
  motion.labels = layout.labels;
  const uint8_t* data = bytes.data() + layout.data_offset;
  const double factor = layout.position_factor;
  for (int f = 0; f < frames; ++f) {
    const uint8_t* frame = data + size_t(f) * layout.frame_bytes;
    for (int m = 0; m < points; ++m) {
      double x, y, z;
      bool missing;
      if (layout.info.float_data) {
        const uint8_t* p = frame + size_t(m) * 16;
        const float fx = F32(p), fy = F32(p + 4), fz = F32(p + 8), residual = F32(p + 12);
        missing = residual < 0 || !std::isfinite(fx) || !std::isfinite(fy) ||
                  !std::isfinite(fz) || (fx == 0 && fy == 0 && fz == 0);
        x = fx;
        y = fy;
        z = fz;
      } else {
        const uint8_t* p = frame + size_t(m) * 8;
        const int16_t ix = I16(p), iy = I16(p + 2), iz = I16(p + 4), residual = I16(p + 6);
        missing = residual < 0 || (ix == 0 && iy == 0 && iz == 0);
        x = ix;
        y = iy;
        z = iz;
      }
      if (missing) continue;
      motion.observed(f, m) = true;
      motion.position_mm(f, 3 * m) = x * factor;
      motion.position_mm(f, 3 * m + 1) = y * factor;
      motion.position_mm(f, 3 * m + 2) = z * factor;
    }
  }
  if (info) *info = std::move(layout.info);
  return motion;
}

Result<streaming::Motion> ReadC3dFile(const std::string& path, C3dFileInfo* info) {
  auto data = ReadFileToString(path);
  if (!data.ok()) return data.status();
  return ReadC3dFromBytes(
      std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(data->data()), data->size()),
      BaseName(path), info);
}

Result<std::string> WriteC3dToBytes(const streaming::Motion& motion, std::string_view name) {
  const std::string who(name);
  if (Status s = CheckMotionShape(motion, name); !s.ok()) return s;
  const int frames = motion.frame_count();
  const int points = motion.marker_count();
  if (frames == 0) return Status::InvalidArgument(who + ": no frames to write");
  if (points == 0) return Status::InvalidArgument(who + ": no markers to write");
  if (points > kMaxPoints) {
    return Status::InvalidArgument(who + ": " + std::to_string(points) +
                                   " markers, a C3D file holds at most 65535");
  }
  if (motion.rate_hz <= 0 || motion.rate_hz > FLT_MAX) {
    return Status::InvalidArgument(who + ": rate_hz " + FormatExact(motion.rate_hz) +
                                   " cannot be written: C3D needs a positive frame rate");
  }
  // 32 characters, as Vicon and QTM write them, or wider for longer labels.
  int width = 32;
  for (const auto& l : motion.labels) {
    if (l.size() > size_t(kMaxLabelBytes)) {
      return Status::InvalidArgument(who + ": label '" + l.substr(0, 32) + "...' has " +
                                     std::to_string(l.size()) + " bytes, C3D allows 255");
    }
    width = std::max(width, int(l.size()));
  }
  const float rate = static_cast<float>(motion.rate_hz);

  // Parameters. DATA_START is fixed-size, so its value is patched in after
  // the section's length is known.
  ParameterWriter pw;
  pw.Group(kGroupPoint, "POINT", "3-D point parameters");
  pw.Group(kGroupAnalog, "ANALOG", "Analog data parameters");
  pw.Group(kGroupTrial, "TRIAL", "Trial parameters");
  pw.Group(kGroupManufacturer, "MANUFACTURER", "Manufacturer information");
  pw.Int16(kGroupPoint, "USED", {}, {static_cast<uint16_t>(points)}, "Number of 3-D points");
  pw.Float(kGroupPoint, "SCALE", {}, {-1.0f}, "Negative: floating-point data");
  pw.Float(kGroupPoint, "RATE", {}, {rate}, "Frames per second");
  const size_t data_start_at =
      pw.Int16(kGroupPoint, "DATA_START", {}, {0}, "First block of 3-D data");
  if (frames <= 0xFFFF) {
    pw.Int16(kGroupPoint, "FRAMES", {}, {static_cast<uint16_t>(frames)}, "Number of frames");
  } else {
    pw.Float(kGroupPoint, "FRAMES", {}, {static_cast<float>(frames)}, "Number of frames");
    pw.Float(kGroupPoint, "LONG_FRAMES", {}, {static_cast<float>(frames)}, "Number of frames");
  }
  pw.Chars(kGroupPoint, "UNITS", {"mm"}, 2, "Units of 3-D data", /*one_string=*/true);
  // A parameter's data must stay within the 16-bit entry offset.
  const int per_chunk = std::min(255, 32000 / width);
  for (int chunk = 0, first = 0; first < points || chunk == 0; ++chunk, first += per_chunk) {
    const int n = std::min(per_chunk, points - first);
    std::vector<std::string> part(motion.labels.begin() + first,
                                  motion.labels.begin() + first + std::max(n, 0));
    const std::string suffix = chunk == 0 ? "" : std::to_string(chunk + 1);
    pw.Chars(kGroupPoint, "LABELS" + suffix, part, width, "Point labels");
    pw.Chars(kGroupPoint, "DESCRIPTIONS" + suffix, part, width, "Point descriptions");
    if (chunk + 1 >= kMaxLabelChunks && first + per_chunk < points) {
      return Status::InvalidArgument(who + ": too many markers with labels this long for C3D");
    }
  }
  pw.Int16(kGroupAnalog, "USED", {}, {0}, "Number of analog channels");
  pw.Float(kGroupAnalog, "RATE", {}, {rate}, "Analog samples per second");
  pw.Float(kGroupAnalog, "GEN_SCALE", {}, {1.0f}, "General scale factor");
  pw.Float(kGroupAnalog, "SCALE", {0}, {}, "Channel scale factors");
  pw.Int16(kGroupAnalog, "OFFSET", {0}, {}, "Channel offsets");
  pw.Chars(kGroupAnalog, "LABELS", {}, 4, "Channel labels");
  pw.Chars(kGroupAnalog, "DESCRIPTIONS", {}, 4, "Channel descriptions");
  pw.Chars(kGroupAnalog, "UNITS", {}, 4, "Channel units");
  const uint32_t last = static_cast<uint32_t>(frames);
  pw.Int16(kGroupTrial, "ACTUAL_START_FIELD", {2}, {1, 0}, "First frame");
  pw.Int16(kGroupTrial, "ACTUAL_END_FIELD", {2},
           {static_cast<uint16_t>(last & 0xFFFF), static_cast<uint16_t>(last >> 16)},
           "Last frame");
  pw.Chars(kGroupManufacturer, "COMPANY", {"mend"}, 4, "", true);
  pw.Chars(kGroupManufacturer, "SOFTWARE", {"mend"}, 4, "", true);
  const std::string version = Version();
  pw.Chars(kGroupManufacturer, "VERSION_LABEL", {version}, int(version.size()), "", true);

  std::string params = pw.bytes();
  params.append(2, '\0');  // a zero name length ends the section
  const size_t param_bytes = 4 + params.size();
  const size_t param_blocks = (param_bytes + kBlockBytes - 1) / kBlockBytes;
  if (param_blocks > 255) {
    return Status::InvalidArgument(who + ": the labels need " + std::to_string(param_blocks) +
                                   " parameter blocks, C3D allows 255");
  }
  const int data_start = 2 + int(param_blocks);
  SetU16(&params, data_start_at, static_cast<uint16_t>(data_start));

  std::string out;
  const size_t data_bytes = size_t(frames) * size_t(points) * 16;
  out.reserve(kBlockBytes * (1 + param_blocks) + data_bytes + kBlockBytes);
  out.assign(kBlockBytes, '\0');
  out[0] = 2;
  out[1] = static_cast<char>(kHeaderKey);
  SetU16(&out, 2, static_cast<uint16_t>(points));
  SetU16(&out, 4, 0);  // analog words per frame
  SetU16(&out, 6, 1);  // first frame
  SetU16(&out, 8, static_cast<uint16_t>(std::min(frames, 0xFFFF)));
  SetU16(&out, 10, 0);  // maximum interpolation gap
  SetF32(&out, 12, -1.0f);
  SetU16(&out, 16, static_cast<uint16_t>(data_start));
  SetU16(&out, 18, 1);  // analog samples per frame: 1 so channel counts never divide by 0
  SetF32(&out, 20, rate);
  out.push_back(1);
  out.push_back(static_cast<char>(kHeaderKey));
  out.push_back(static_cast<char>(param_blocks));
  out.push_back(static_cast<char>(kC3dProcessorIntel));
  out += params;
  out.resize(kBlockBytes * (1 + param_blocks), '\0');

  for (int f = 0; f < frames; ++f) {
    for (int m = 0; m < points; ++m) {
      if (!motion.observed(f, m)) {
        PutF32(&out, 0.0f);
        PutF32(&out, 0.0f);
        PutF32(&out, 0.0f);
        PutF32(&out, -1.0f);
        continue;
      }
      for (int k = 0; k < 3; ++k) {
        const double v = motion.position_mm(f, 3 * m + k);
        if (std::abs(v) > double(FLT_MAX)) {
          return Status::InvalidArgument(who + ": marker '" + motion.labels[m] + "' at frame " +
                                         std::to_string(f) + " is too large for float32");
        }
        PutF32(&out, static_cast<float>(v));
      }
      PutF32(&out, 0.0f);  // residual 0, no camera mask
    }
  }
  out.resize((out.size() + kBlockBytes - 1) / kBlockBytes * kBlockBytes, '\0');
  return out;
}

Status WriteC3dFile(const std::string& path, const streaming::Motion& motion) {
  auto bytes = WriteC3dToBytes(motion, BaseName(path));
  if (!bytes.ok()) return bytes.status();
  return WriteStringToFile(path, *bytes);
}

}  // namespace mend::client
