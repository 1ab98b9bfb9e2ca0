// Simulated occlusions: the gap protocols `mend eval` and `mend replay
// --occlude` cut into a complete recording. Seeded and deterministic: the same
// (mask, rate, protocol, seed) always gives the same cut, on every platform
// (the generator is std::mt19937_64, whose output the standard fixes, and the
// draws use no implementation-defined distribution).
//
// Protocols (f = frame rate in Hz, so f frames = 1 s):
//   short   5 random markers, each with 1-10 gaps of 0.25 f frames starting at
//           random frames in the first 80% of the recording;
//   long    the same with gaps of 2 f frames (Tits et al. 2018);
//   burst   3 times, 40% of the markers vanish together for f frames;
//   edge    3 markers missing for the first f frames, 3 others for the last f;
//   flicker runs of 1-10 frames cut at random until 10% of all marker-frames
//           are missing.
// After cutting, any frame left with fewer than 3 visible markers gets cut
// markers restored (in marker order) until it has 3 (or all it had).
// Only entries that were observed can be cut.
#ifndef MEND_STREAMING_OCCLUSION_H_
#define MEND_STREAMING_OCCLUSION_H_

#include <cstdint>
#include <string>
#include <vector>

#include "streaming/motion.h"
#include "streaming/status.h"

namespace mend::streaming {

enum class OcclusionProtocol { kShort, kLong, kBurst, kEdge, kFlicker };

const char* OcclusionProtocolName(OcclusionProtocol p);
Result<OcclusionProtocol> ParseOcclusionProtocol(const std::string& name);
std::vector<OcclusionProtocol> AllOcclusionProtocols();

// Returns `observed` with the protocol's gaps cut out. Errors: rate <= 0, or a
// recording too small for the protocol (fewer frames than one gap, fewer than
// 6 markers for `edge`).
Result<Mask> CutOcclusions(const Mask& observed, double rate_hz, OcclusionProtocol protocol,
                           uint64_t seed);

}  // namespace mend::streaming

#endif  // MEND_STREAMING_OCCLUSION_H_
