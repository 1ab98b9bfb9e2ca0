#include "client/motion_io.h"

#include "client/c3d.h"
#include "client/csv.h"
#include "client/format_util.h"
#include "client/trc.h"

namespace mend::client {

const char* MotionFormatName(MotionFormat format) {
  switch (format) {
    case MotionFormat::kC3d: return "c3d";
    case MotionFormat::kTrc: return "trc";
    case MotionFormat::kCsv: return "csv";
  }
  return "unknown";
}

Result<MotionFormat> MotionFormatForPath(std::string_view path) {
  const std::string base = BaseName(path);
  const size_t dot = base.find_last_of('.');
  std::string ext = dot == std::string::npos ? std::string() : base.substr(dot + 1);
  for (char& c : ext) {
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  }
  if (ext == "c3d") return MotionFormat::kC3d;
  if (ext == "trc") return MotionFormat::kTrc;
  if (ext == "csv") return MotionFormat::kCsv;
  return Status::InvalidArgument(std::string(path) +
                                 ": unknown motion file extension (use .c3d, .trc or .csv)");
}

Result<streaming::Motion> ReadMotion(const std::string& path) {
  auto format = MotionFormatForPath(path);
  if (!format.ok()) return format.status();
  switch (*format) {
    case MotionFormat::kC3d: return ReadC3dFile(path);
    case MotionFormat::kTrc: return ReadTrcFile(path);
    case MotionFormat::kCsv: return ReadCsvFile(path);
  }
  return Status::Internal("unhandled motion format");
}

Status WriteMotion(const std::string& path, const streaming::Motion& motion) {
  auto format = MotionFormatForPath(path);
  if (!format.ok()) return format.status();
  switch (*format) {
    case MotionFormat::kC3d: return WriteC3dFile(path, motion);
    case MotionFormat::kTrc: return WriteTrcFile(path, motion);
    case MotionFormat::kCsv: return WriteCsvFile(path, motion);
  }
  return Status::Internal("unhandled motion format");
}

bool IsUnlabelledChannel(std::string_view label) { return !label.empty() && label[0] == '*'; }

std::vector<std::string> DropUnlabelledChannels(streaming::Motion* motion) {
  std::vector<std::string> dropped;
  std::vector<int> keep;
  std::vector<int> new_index(motion->labels.size(), -1);
  for (int m = 0; m < motion->marker_count(); ++m) {
    if (IsUnlabelledChannel(motion->labels[size_t(m)])) {
      dropped.push_back(motion->labels[size_t(m)]);
    } else {
      new_index[size_t(m)] = static_cast<int>(keep.size());
      keep.push_back(m);
    }
  }
  if (dropped.empty()) return dropped;
  const int frames = motion->frame_count();
  const int kept = static_cast<int>(keep.size());
  Eigen::MatrixXd position(frames, 3 * kept);
  streaming::Mask observed(frames, kept);
  std::vector<std::string> labels;
  labels.reserve(keep.size());
  for (int j = 0; j < kept; ++j) {
    const int m = keep[size_t(j)];
    position.middleCols(3 * j, 3) = motion->position_mm.middleCols(3 * m, 3);
    observed.col(j) = motion->observed.col(m);
    labels.push_back(std::move(motion->labels[size_t(m)]));
  }
  std::vector<streaming::Bone> skeleton;
  for (const auto& b : motion->skeleton) {
    if (b.a < 0 || b.b < 0 || b.a >= int(new_index.size()) || b.b >= int(new_index.size())) continue;
    const int a = new_index[size_t(b.a)], c = new_index[size_t(b.b)];
    if (a >= 0 && c >= 0) skeleton.push_back(streaming::Bone{a, c, b.length_mm});
  }
  motion->position_mm = std::move(position);
  motion->observed = std::move(observed);
  motion->labels = std::move(labels);
  motion->skeleton = std::move(skeleton);
  return dropped;
}

}  // namespace mend::client
