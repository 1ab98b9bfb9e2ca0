#include "streaming/occlusion.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

namespace mend::streaming {
namespace {

// Uniform integer in [lo, hi] from the raw 64-bit stream (portable).
int Draw(std::mt19937_64& rng, int lo, int hi) {
  const uint64_t span = static_cast<uint64_t>(hi - lo) + 1;
  return lo + static_cast<int>(rng() % span);
}

std::vector<int> PickMarkers(std::mt19937_64& rng, int markers, int count) {
  std::vector<int> all(markers);
  std::iota(all.begin(), all.end(), 0);
  for (int i = 0; i < std::min(count, markers); ++i) {
    std::swap(all[i], all[Draw(rng, i, markers - 1)]);
  }
  all.resize(std::min(count, markers));
  return all;
}

void CutRun(Mask* cut, int marker, int start, int length) {
  const int frames = static_cast<int>(cut->rows());
  for (int f = std::max(0, start); f < std::min(frames, start + length); ++f) (*cut)(f, marker) = true;
}

}  // namespace

const char* OcclusionProtocolName(OcclusionProtocol p) {
  switch (p) {
    case OcclusionProtocol::kShort: return "short";
    case OcclusionProtocol::kLong: return "long";
    case OcclusionProtocol::kBurst: return "burst";
    case OcclusionProtocol::kEdge: return "edge";
    case OcclusionProtocol::kFlicker: return "flicker";
  }
  return "unknown";
}

Result<OcclusionProtocol> ParseOcclusionProtocol(const std::string& name) {
  for (auto p : AllOcclusionProtocols()) {
    if (name == OcclusionProtocolName(p)) return p;
  }
  return Status::InvalidArgument("unknown occlusion protocol '" + name +
                                 "' (expected short, long, burst, edge or flicker)");
}

std::vector<OcclusionProtocol> AllOcclusionProtocols() {
  return {OcclusionProtocol::kShort, OcclusionProtocol::kLong, OcclusionProtocol::kBurst,
          OcclusionProtocol::kEdge, OcclusionProtocol::kFlicker};
}

Result<Mask> CutOcclusions(const Mask& observed, double rate_hz, OcclusionProtocol protocol,
                           uint64_t seed) {
  const int frames = static_cast<int>(observed.rows());
  const int markers = static_cast<int>(observed.cols());
  if (!(rate_hz > 0)) return Status::InvalidArgument("occlusion: frame rate must be > 0");
  if (frames < 2 || markers < 1) return Status::InvalidArgument("occlusion: recording is empty");
  std::mt19937_64 rng(seed ^ (0x9E3779B97F4A7C15ull * (static_cast<uint64_t>(protocol) + 1)));
  Mask cut = Mask::Constant(frames, markers, false);
  const int one_second = std::max(1, static_cast<int>(std::lround(rate_hz)));

  switch (protocol) {
    case OcclusionProtocol::kShort:
    case OcclusionProtocol::kLong: {
      const int length = protocol == OcclusionProtocol::kShort
                             ? std::max(1, static_cast<int>(std::lround(0.25 * rate_hz)))
                             : 2 * one_second;
      if (length >= frames) return Status::InvalidArgument("occlusion: recording shorter than one gap");
      const int last_start = std::max(0, static_cast<int>(0.8 * frames) - 1);
      for (int m : PickMarkers(rng, markers, 5)) {
        const int gaps = Draw(rng, 1, 10);
        for (int g = 0; g < gaps; ++g) CutRun(&cut, m, Draw(rng, 0, last_start), length);
      }
      break;
    }
    case OcclusionProtocol::kBurst: {
      const int length = one_second;
      if (length >= frames) return Status::InvalidArgument("occlusion: recording shorter than one burst");
      const int count = std::max(1, static_cast<int>(std::lround(0.4 * markers)));
      for (int b = 0; b < 3; ++b) {
        const int start = Draw(rng, 0, frames - length);
        for (int m : PickMarkers(rng, markers, count)) CutRun(&cut, m, start, length);
      }
      break;
    }
    case OcclusionProtocol::kEdge: {
      if (markers < 6) return Status::InvalidArgument("occlusion: edge needs at least 6 markers");
      if (2 * one_second > frames) return Status::InvalidArgument("occlusion: recording shorter than 2 s");
      auto picked = PickMarkers(rng, markers, 6);
      for (int i = 0; i < 3; ++i) CutRun(&cut, picked[i], 0, one_second);
      for (int i = 3; i < 6; ++i) CutRun(&cut, picked[i], frames - one_second, one_second);
      break;
    }
    case OcclusionProtocol::kFlicker: {
      const int64_t available = observed.count();
      const int64_t target = static_cast<int64_t>(0.10 * static_cast<double>(frames) * markers);
      int64_t done = 0;
      // Bounded: each try cuts at least one new entry with good probability.
      for (int64_t tries = 0; done < std::min(target, available) && tries < 100 * (target + 1); ++tries) {
        const int m = Draw(rng, 0, markers - 1);
        const int length = Draw(rng, 1, 10);
        const int start = Draw(rng, 0, frames - 1);
        for (int f = start; f < std::min(frames, start + length) && done < target; ++f) {
          if (!cut(f, m) && observed(f, m)) {
            cut(f, m) = true;
            ++done;
          }
        }
      }
      break;
    }
  }

  Mask out = observed && !cut;
  for (int f = 0; f < frames; ++f) {
    int visible = static_cast<int>(out.row(f).count());
    const int want = std::min<int>(3, static_cast<int>(observed.row(f).count()));
    for (int m = 0; m < markers && visible < want; ++m) {
      if (observed(f, m) && !out(f, m)) {
        out(f, m) = true;
        ++visible;
      }
    }
  }
  return out;
}

}  // namespace mend::streaming
