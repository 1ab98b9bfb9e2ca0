// `mend info FILE`: what a recording holds and how much of it is missing.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <string>
#include <vector>

#include "client/c3d.h"
#include "client/motion_io.h"
#include "client/tool/command.h"
#include "streaming/motion.h"

namespace mend::tool {
namespace {

constexpr int kMostMissingShown = 10;

const char* kUsage =
    "usage: mend info FILE [--json] [--keep-unlabelled]\n"
    "\n"
    "Prints the frames, rate, duration and markers of a .c3d, .trc or .csv recording\n"
    "and a gap report: missing fraction, number of gaps, gap lengths (min / median /\n"
    "p90 / max), most markers missing at once, and the most-missing markers.\n"
    "\n"
    "  --json              one JSON object instead of text\n"
    "  --keep-unlabelled   keep unlabelled channels ('*0', '*1', ...) in the report;\n"
    "                      by default they are dropped and listed\n";

struct GapLengths {
  double min = 0, median = 0, p90 = 0, max = 0;
};

// Median: the middle value (mean of the two middle ones for an even count).
// p90: nearest rank, the smallest length with at least 90% of gaps at or
// below it.
GapLengths Summarize(const std::vector<int>& sorted) {
  GapLengths g;
  if (sorted.empty()) return g;
  const size_t n = sorted.size();
  g.min = sorted.front();
  g.max = sorted.back();
  g.median = n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
  const size_t rank = static_cast<size_t>(std::ceil(0.9 * double(n)));
  g.p90 = sorted[std::max<size_t>(rank, 1) - 1];
  return g;
}

std::string JsonString(const std::string& s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20) {
          char buffer[8];
          std::snprintf(buffer, sizeof(buffer), "\\u%04x", c);
          out += buffer;
        } else {
          out.push_back(static_cast<char>(c));
        }
    }
  }
  return out + "\"";
}

std::string Fmt(const char* format, double v) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), format, v);
  return buffer;
}

// %.17g would print 0.1 as 0.10000000000000001; this is short but exact
// enough for a report.
std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  return Fmt("%.10g", v);
}

std::string JsonStringArray(const std::vector<std::string>& v) {
  std::string out = "[";
  for (size_t i = 0; i < v.size(); ++i) out += (i ? "," : "") + JsonString(v[i]);
  return out + "]";
}

int RunInfo(const Args& args) {
  if (args.Has("help")) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  const auto unknown = args.Unknown({"json", "keep-unlabelled"});
  if (!unknown.empty() || args.positional().size() != 1) {
    if (!unknown.empty()) std::fprintf(stderr, "mend info: unknown flag %s\n", unknown[0].c_str());
    std::fputs(kUsage, stderr);
    return 2;
  }
  const std::string path = args.positional()[0];
  auto format = client::MotionFormatForPath(path);
  if (!format.ok()) {
    std::fprintf(stderr, "mend info: %s\n", format.status().message().c_str());
    return 1;
  }
  client::C3dFileInfo c3d;
  auto read = *format == client::MotionFormat::kC3d ? client::ReadC3dFile(path, &c3d)
                                                    : client::ReadMotion(path);
  if (!read.ok()) {
    std::fprintf(stderr, "mend info: %s\n", read.status().message().c_str());
    return 1;
  }
  streaming::Motion motion = std::move(*read);
  const int channels = motion.marker_count();
  std::vector<std::string> dropped;
  std::vector<std::string> unlabelled_kept;
  if (args.Has("keep-unlabelled")) {
    for (const auto& l : motion.labels) {
      if (client::IsUnlabelledChannel(l)) unlabelled_kept.push_back(l);
    }
  } else {
    dropped = client::DropUnlabelledChannels(&motion);
  }

  const int frames = motion.frame_count();
  const int markers = motion.marker_count();
  const double rate = motion.rate_hz;
  const double duration_s = rate > 0 ? frames / rate : 0.0;
  const streaming::GapReport gaps = streaming::ComputeGapReport(motion.observed);
  const GapLengths len = Summarize(gaps.gap_lengths);
  auto seconds = [&](double f) { return rate > 0 ? f / rate : 0.0; };

  std::vector<int> order(static_cast<size_t>(markers));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return gaps.missing_per_marker[size_t(a)] > gaps.missing_per_marker[size_t(b)];
  });
  std::vector<int> most;
  for (int m : order) {
    if (int(most.size()) == kMostMissingShown || gaps.missing_per_marker[size_t(m)] == 0) break;
    most.push_back(m);
  }
  auto missing_pct = [&](int m) {
    return frames ? 100.0 * gaps.missing_per_marker[size_t(m)] / frames : 0.0;
  };

  std::string format_text = client::MotionFormatName(*format);
  if (*format == client::MotionFormat::kC3d) {
    format_text += std::string(" (Intel, ") + (c3d.float_data ? "float" : "integer") +
                   " data, POINT:SCALE " + Fmt("%g", c3d.point_scale) + ", first frame " +
                   std::to_string(c3d.first_frame) + ")";
  }

  if (args.Has("json")) {
    std::string j = "{";
    j += "\"file\":" + JsonString(path);
    j += ",\"format\":" + JsonString(client::MotionFormatName(*format));
    j += ",\"frames\":" + std::to_string(frames);
    j += ",\"rate_hz\":" + JsonNumber(rate);
    j += ",\"duration_s\":" + JsonNumber(duration_s);
    j += ",\"channels\":" + std::to_string(channels);
    j += ",\"markers\":" + std::to_string(markers);
    j += ",\"labels\":" + JsonStringArray(motion.labels);
    j += ",\"unlabelled_dropped\":" + JsonStringArray(dropped);
    j += ",\"unlabelled_kept\":" + JsonStringArray(unlabelled_kept);
    j += ",\"marker_frames\":" + std::to_string(gaps.marker_frames);
    j += ",\"missing_marker_frames\":" + std::to_string(gaps.missing_marker_frames);
    j += ",\"missing_fraction\":" + JsonNumber(gaps.missing_fraction());
    j += ",\"gap_count\":" + std::to_string(gaps.gap_count);
    j += ",\"gap_frames\":{\"min\":" + JsonNumber(len.min) + ",\"median\":" +
         JsonNumber(len.median) + ",\"p90\":" + JsonNumber(len.p90) + ",\"max\":" +
         JsonNumber(len.max) + "}";
    j += ",\"gap_seconds\":{\"min\":" + JsonNumber(seconds(len.min)) + ",\"median\":" +
         JsonNumber(seconds(len.median)) + ",\"p90\":" + JsonNumber(seconds(len.p90)) +
         ",\"max\":" + JsonNumber(seconds(len.max)) + "}";
    j += ",\"max_missing_in_one_frame\":" + std::to_string(gaps.max_missing_in_one_frame);
    j += ",\"most_missing\":[";
    for (size_t i = 0; i < most.size(); ++i) {
      const int m = most[i];
      j += std::string(i ? "," : "") + "{\"label\":" + JsonString(motion.labels[size_t(m)]) +
           ",\"missing_frames\":" + std::to_string(gaps.missing_per_marker[size_t(m)]) +
           ",\"missing_fraction\":" + JsonNumber(missing_pct(m) / 100.0) + "}";
    }
    j += "]}\n";
    std::fputs(j.c_str(), stdout);
    return 0;
  }

  std::printf("%-13s %s\n", "file", path.c_str());
  std::printf("%-13s %s\n", "format", format_text.c_str());
  std::printf("%-13s %d at %g Hz (%.3f s)\n", "frames", frames, rate, duration_s);
  std::string unlabelled;
  if (!dropped.empty()) {
    unlabelled = "; " + std::to_string(dropped.size()) + " of " + std::to_string(channels) +
                 " channels unlabelled and dropped:";
    for (const auto& d : dropped) unlabelled += " " + d;
    unlabelled += " (--keep-unlabelled keeps them)";
  } else if (!unlabelled_kept.empty()) {
    unlabelled = "; " + std::to_string(unlabelled_kept.size()) + " unlabelled channels kept";
  }
  std::printf("%-13s %d%s\n", "markers", markers, unlabelled.c_str());
  std::string line;
  for (const auto& l : motion.labels) {
    if (!line.empty() && line.size() + l.size() + 1 > 86) {
      std::printf("%-13s %s\n", "", line.c_str());
      line.clear();
    }
    line += (line.empty() ? "" : " ") + l;
  }
  if (!line.empty()) std::printf("%-13s %s\n", "", line.c_str());
  std::printf("%-13s %.2f%% of %lld marker-frames (%lld)\n", "missing",
              100.0 * gaps.missing_fraction(), static_cast<long long>(gaps.marker_frames),
              static_cast<long long>(gaps.missing_marker_frames));
  if (gaps.gap_count == 0) {
    std::printf("%-13s none\n", "gaps");
  } else {
    std::printf("%-13s %d; length min %g / median %g / p90 %g / max %g frames\n", "gaps",
                gaps.gap_count, len.min, len.median, len.p90, len.max);
    std::printf("%-13s (%.3f / %.3f / %.3f / %.3f s)\n", "", seconds(len.min),
                seconds(len.median), seconds(len.p90), seconds(len.max));
  }
  std::printf("%-13s up to %d of %d markers missing in one frame\n", "at once",
              gaps.max_missing_in_one_frame, markers);
  if (most.empty()) {
    std::printf("%-13s none\n", "most missing");
  } else {
    for (size_t i = 0; i < most.size(); ++i) {
      const int m = most[i];
      std::printf("%-13s %-16s %6.2f%% (%d frames)\n", i == 0 ? "most missing" : "",
                  motion.labels[size_t(m)].c_str(), missing_pct(m),
                  gaps.missing_per_marker[size_t(m)]);
    }
  }
  return 0;
}

}  // namespace

MEND_COMMAND(info, "frames, rate, markers and a gap report of a recording", RunInfo, "json",
             "keep-unlabelled");

}  // namespace mend::tool
