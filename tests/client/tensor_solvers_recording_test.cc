// The baseline and tensor window solvers on real recordings with gaps cut into
// complete data (streaming/occlusion.h protocols), scored against the truth
// (streaming/metrics.h).
#include <string>

#include <gtest/gtest.h>

#include "client/motion_io.h"
#include "streaming/metrics.h"
#include "streaming/occlusion.h"
#include "streaming/solvers/registry.h"

namespace mend::client {
namespace {

using streaming::Mask;
using streaming::Motion;
using streaming::OcclusionProtocol;

Motion Load(const std::string& path) {
  Result<Motion> m = ReadMotion(path);
  EXPECT_TRUE(m.ok()) << m.status().ToString();
  if (!m.ok()) return Motion{};
  DropUnlabelledChannels(&*m);
  return std::move(*m);
}

std::string Bundled85_02() { return std::string(MEND_SOURCE_DIR) + "/data/85_02.c3d"; }
std::string SharedHdm() { return std::string(MEND_SOURCE_DIR) + "/../shared/data/HDM_mm_01-02_03_120.c3d"; }

// Mean 3D error (mm) of `method` over the cut marker-frames, averaged over seeds.
double MeanError(const Motion& truth, const std::string& method, OcclusionProtocol protocol, int seeds,
                 const streaming::solvers::SolverParams& params = {}) {
  auto solver = streaming::solvers::MakeSolver(method, params);
  EXPECT_TRUE(solver.ok()) << solver.status().ToString();
  if (!solver.ok()) return 1e9;
  double sum = 0;
  for (int seed = 1; seed <= seeds; ++seed) {
    Result<Mask> cut = streaming::CutOcclusions(truth.observed, truth.rate_hz, protocol, seed);
    EXPECT_TRUE(cut.ok()) << cut.status().ToString();
    if (!cut.ok()) return 1e9;
    auto solved = (*solver)->Solve(streaming::solvers::WindowProblem(truth.position_mm, *cut));
    EXPECT_TRUE(solved.ok()) << solved.status().ToString();
    if (!solved.ok()) return 1e9;
    EXPECT_TRUE(solved->completed_mm.allFinite()) << method;
    EXPECT_FALSE(solved->summary.fallback_used) << method << ": " << solved->summary.notes;
    sum += streaming::MeasureFill(truth, *cut, solved->completed_mm, {}).mean_mm;
  }
  return sum / seeds;
}

TEST(PcaFillerRecording, LongGapsOn85_02BeatLinearInterpolation) {
  const Motion truth = Load(Bundled85_02());
  ASSERT_EQ(truth.marker_count(), 41);
  const double pca = MeanError(truth, "pca", OcclusionProtocol::kLong, 3);
  const double linear = MeanError(truth, "linear", OcclusionProtocol::kLong, 3);
  // Measured: pca ~140 mm, linear ~660 mm (a fast whole-body twist).
  EXPECT_LT(pca, 0.5 * linear) << "pca " << pca << " linear " << linear;
}

TEST(PcaFillerRecording, ShortGapsAndEdgesOn85_02BeatLinearInterpolation) {
  const Motion truth = Load(Bundled85_02());
  for (OcclusionProtocol p : {OcclusionProtocol::kShort, OcclusionProtocol::kEdge}) {
    const double pca = MeanError(truth, "pca", p, 2);
    const double linear = MeanError(truth, "linear", p, 2);
    EXPECT_LT(pca, 0.5 * linear) << streaming::OcclusionProtocolName(p) << ": pca " << pca << " linear " << linear;
  }
}

TEST(PcaFillerRecording, LongGapsOnHdm05BeatLinearInterpolation) {
  const Motion truth = Load(SharedHdm());
  ASSERT_EQ(truth.marker_count(), 41);
  const double pca = MeanError(truth, "pca", OcclusionProtocol::kLong, 2);
  const double linear = MeanError(truth, "linear", OcclusionProtocol::kLong, 2);
  // Measured: pca ~8 mm, linear ~185 mm; the original reaches 5.3 mm on its cuts.
  EXPECT_LT(pca, 15.0);
  EXPECT_LT(pca, 0.2 * linear) << "pca " << pca << " linear " << linear;
}

// The tensor methods with their registry defaults (rigid normalisation on).
// A few seconds each in a release build, so labelled slow (skipped under
// sanitizers).
TEST(TensorSolversRecordingSlow, TuckerAndCpOn85_02BeatLinearAndPcaOnBursts) {
  const Motion truth = Load(Bundled85_02());
  const double linear_long = MeanError(truth, "linear", OcclusionProtocol::kLong, 1);
  const double pca_burst = MeanError(truth, "pca", OcclusionProtocol::kBurst, 1);
  for (const char* method : {"tucker", "cp"}) {
    const double lng = MeanError(truth, method, OcclusionProtocol::kLong, 1);
    EXPECT_LT(lng, 0.5 * linear_long) << method << " long " << lng << " linear " << linear_long;
    // Measured: tucker ~60 mm, cp ~80 mm, pca ~170 mm when 40% of the markers
    // vanish together: the low-rank model uses every other frame.
    const double burst = MeanError(truth, method, OcclusionProtocol::kBurst, 1);
    EXPECT_LT(burst, pca_burst) << method << " burst " << burst << " pca " << pca_burst;
  }
}

}  // namespace
}  // namespace mend::client
