#include "streaming/solvers/registry.h"

#include <charconv>
#include <cmath>

#include "streaming/solvers/cp_completion.h"
#include "streaming/solvers/gap_bridge.h"
#include "streaming/solvers/linear_interpolation.h"
#include "streaming/solvers/bone_length.h"
#include "streaming/solvers/local_low_rank.h"
#include "streaming/solvers/pca_filler.h"
#include "streaming/solvers/rigid_normalization.h"
#include "streaming/solvers/robust.h"
#include "streaming/solvers/schatten_p.h"
#include "streaming/solvers/smooth_low_rank.h"
#include "streaming/solvers/soft_impute.h"
#include "streaming/solvers/svt.h"
#include "streaming/solvers/trajectory.h"
#include "streaming/solvers/truncated_nuclear.h"
#include "streaming/solvers/spline_interpolation.h"
#include "streaming/solvers/tucker_completion.h"

namespace mend::streaming::solvers {

// Solver headers (each declares its factory Make<Name>Solver(const SolverParams&)).
// Adding a solver: one #include here and one line in kEntries below.

namespace {

struct Entry {
  const char* name;
  const char* summary;
  SolverFactory make;
  bool rigid_by_default;
  bool bridge_by_default;  // gap_bridge.h: model + its own error at the gap ends
};

// The table. Baselines first, then matrix methods, then tensor methods.
// ONE LINE PER SOLVER:
//   {"name", "summary", &MakeXxxSolver, rigid_by_default, bridge_by_default},
const Entry kEntries[] = {
    {"linear", "baseline: linear interpolation in time per marker, held at the ends", &MakeLinearSolver, false, false},
    {"spline", "baseline: not-a-knot cubic spline through all observed frames, held at the ends", &MakeSplineSolver, false, false},
    {"pca", "baseline: Gloersen-Federolf 2016 distance-weighted PCA filler (PredictMissingMarkers, R2)", &MakePcaFillerSolver, false, false},
    {"soft_impute", "nuclear norm, soft-impute lambda path with warm starts (Eq. 21, 40)", &MakeSoftImputeSolver, true, false},
    {"svt", "nuclear norm by singular value thresholding, Cai-Candes-Shen (Eq. 21, Alg. 2)", &MakeSvtSolver, true, false},
    {"local_low_rank", "per-body-part weighted soft-impute, locally aligned, bridged at gap ends (Eqs. 21, 24-25; the offline default)", &MakeLocalLowRankSolver, false, true},
    {"truncated_nuclear", "truncated nuclear norm, two-step TNNR-ADMM of Hu et al. (Eq. 16)", &MakeTruncatedNuclearSolver, true, false},
    {"schatten_p", "Schatten-p quasi-norm by generalized singular value thresholding (Sec. 5.2)", &MakeSchattenPSolver, true, false},
    {"weighted_schatten_p", "weighted Schatten-p by reweighted GST (Sec. 5.2.2)", &MakeWeightedSchattenPSolver, true, false},
    {"smooth_low_rank", "nuclear norm + second-difference smoothness by ADMM (Eq. 23 without E, Eq. 13)", &MakeSmoothLowRankSolver, true, false},
    {"robust", "low rank + smoothness + sparse error M = X + E by ADMM; flags/replaces outliers (Eq. 23)", &MakeRobustSolver, true, false},
    {"cp", "CP tensor completion, frames x markers x 3, ALS with EM imputation (Eq. 33)", &MakeCpSolver, true, false},
    {"smooth_cp", "CP completion with a difference penalty on the temporal factor (Eq. 34)", &MakeSmoothCpSolver, true, false},
    {"tucker", "Tucker completion with orthogonal factors by Prox-BCD (Eq. 36, Alg. 5)", &MakeTuckerSolver, true, false},
    {"tucker_tnn", "Tucker completion + temporal nuclear norm (Eq. 37, Alg. 5)", &MakeTuckerTnnSolver, true, false},
    {nullptr, nullptr, nullptr, false, false},  // sentinel, keeps the table non-empty; skipped
};

}  // namespace

Status ParseSolverParam(const std::string& text, SolverParams* params) {
  const size_t eq = text.find('=');
  const std::string key = text.substr(0, eq);
  if (key.empty()) return Status::InvalidArgument("solver parameter '" + text + "' has no key (want key=value)");
  (*params)[key] = eq == std::string::npos ? std::string("1") : text.substr(eq + 1);
  return Status::Ok();
}

std::vector<SolverInfo> ListSolvers() {
  std::vector<SolverInfo> out;
  for (const Entry& e : kEntries) {
    if (e.name == nullptr) continue;
    out.push_back({e.name, e.summary, e.rigid_by_default});
  }
  return out;
}

Result<std::unique_ptr<WindowSolver>> MakeSolver(const std::string& name, const SolverParams& params) {
  const Entry* entry = nullptr;
  std::string known;
  for (const Entry& e : kEntries) {
    if (e.name == nullptr) continue;
    known += (known.empty() ? "" : ", ") + std::string(e.name);
    if (name == e.name) entry = &e;
  }
  if (entry == nullptr) {
    return Status::NotFound("unknown solver '" + name + "' (known: " + known + ")");
  }
  // The generic keys are handled here; the factory sees and checks the rest.
  SolverParams own = params;
  SolverParams generic_params;
  for (const char* k : {"rigid", "rigid_passes", "rigid_weighted", "rigid_weight_floor_mm", "rigid_gappy_weight", "bones",
                        "bones_rounds", "trajectory_frames", "trajectory_stride", "bridge", "bridge_frames",
                        "bridge_keep", "bridge_min_visible", "bridge_decay_frames", "bridge_fuse"}) {
    if (auto it = own.find(k); it != own.end()) {
      generic_params[k] = it->second;
      own.erase(it);
    }
  }
  bool rigid = entry->rigid_by_default;
  bool bones = false;
  int trajectory_frames = 0;
  ParamReader generic(name, generic_params);
  generic.Read("rigid", &rigid);
  RigidNormalizationOptions rigid_options;
  generic.Read("rigid_passes", &rigid_options.passes);
  generic.Read("rigid_weighted", &rigid_options.weighted);
  generic.Read("rigid_weight_floor_mm", &rigid_options.weight_floor_mm);
  generic.Read("rigid_gappy_weight", &rigid_options.gappy_weight);
  generic.Read("bones", &bones);
  BoneLengthOptions bone_options;
  generic.Read("bones_rounds", &bone_options.rounds);
  generic.Read("trajectory_frames", &trajectory_frames);
  TrajectoryOptions trajectory_options;
  generic.Read("trajectory_stride", &trajectory_options.stride_frames);
  bool bridge = entry->bridge_by_default;
  GapBridgeOptions bridge_options;
  generic.Read("bridge", &bridge);
  generic.Read("bridge_frames", &bridge_options.side_frames);
  generic.Read("bridge_keep", &bridge_options.keep_fraction);
  generic.Read("bridge_min_visible", &bridge_options.min_visible);
  generic.Read("bridge_decay_frames", &bridge_options.decay_frames);
  generic.Read("bridge_fuse", &bridge_options.fuse_spline);
  if (Status s = generic.Finish(); !s.ok()) return s;
  if (Status s = bridge_options.Validate(); !s.ok()) return Status::InvalidArgument(name + ": " + s.message());
  if (Status s = rigid_options.Validate(); !s.ok()) return Status::InvalidArgument(name + ": " + s.message());
  if (Status s = bone_options.Validate(); !s.ok()) return Status::InvalidArgument(name + ": " + s.message());
  if (trajectory_frames < 0) {
    return Status::InvalidArgument(name + ": trajectory_frames must be >= 0 (0 = off)");
  }
  if (trajectory_frames > 0) {
    trajectory_options.segment_frames = trajectory_frames;
    if (Status s = trajectory_options.Validate(); !s.ok()) return Status::InvalidArgument(name + ": " + s.message());
  }
  Result<std::unique_ptr<WindowSolver>> made = entry->make(own);
  if (!made.ok()) return made.status();
  std::unique_ptr<WindowSolver> solver = std::move(made.value());
  if (trajectory_frames > 0) solver = std::make_unique<TrajectorySolver>(std::move(solver), trajectory_options);
  if (bones) solver = std::make_unique<BoneLengthSolver>(std::move(solver), bone_options);
  if (rigid) solver = std::make_unique<RigidNormalizedSolver>(std::move(solver), rigid_options);
  if (bridge) solver = std::make_unique<GapBridgeSolver>(std::move(solver), bridge_options);
  return solver;
}

// ---- ParamReader ----

const std::string* ParamReader::Find(const std::string& key) {
  used_.insert(key);
  auto it = params_.find(key);
  return it == params_.end() ? nullptr : &it->second;
}

void ParamReader::Read(const std::string& key, double* value) {
  const std::string* text = Find(key);
  if (text == nullptr) return;
  double v = 0;
  auto [ptr, ec] = std::from_chars(text->data(), text->data() + text->size(), v);
  if (ec != std::errc() || ptr != text->data() + text->size() || !std::isfinite(v)) {
    if (error_.empty()) error_ = key + "=" + *text + " is not a finite number";
    return;
  }
  *value = v;
}

void ParamReader::Read(const std::string& key, int* value) {
  const std::string* text = Find(key);
  if (text == nullptr) return;
  int v = 0;
  auto [ptr, ec] = std::from_chars(text->data(), text->data() + text->size(), v);
  if (ec != std::errc() || ptr != text->data() + text->size()) {
    if (error_.empty()) error_ = key + "=" + *text + " is not an integer";
    return;
  }
  *value = v;
}

void ParamReader::Read(const std::string& key, bool* value) {
  const std::string* text = Find(key);
  if (text == nullptr) return;
  if (*text == "1" || *text == "true" || *text == "on" || *text == "yes") {
    *value = true;
  } else if (*text == "0" || *text == "false" || *text == "off" || *text == "no") {
    *value = false;
  } else if (error_.empty()) {
    error_ = key + "=" + *text + " is not a boolean (0/1)";
  }
}

void ParamReader::Read(const std::string& key, std::string* value) {
  const std::string* text = Find(key);
  if (text != nullptr) *value = *text;
}

Status ParamReader::Finish() const {
  if (!error_.empty()) return Status::InvalidArgument(solver_ + ": " + error_);
  for (const auto& [key, v] : params_) {
    if (used_.count(key) == 0) {
      std::string known;
      for (const std::string& k : used_) known += (known.empty() ? "" : ", ") + k;
      return Status::InvalidArgument(solver_ + ": unknown parameter '" + key + "' (known: " + known + ")");
    }
  }
  return Status::Ok();
}

}  // namespace mend::streaming::solvers
