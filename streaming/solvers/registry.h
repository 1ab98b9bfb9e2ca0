// Solver registry: every window solver by name, for `mend fill --method NAME`,
// `mend eval --method all`, benchmarks and the daemon's configuration.
//
// Adding a solver is one line in the table in registry.cc:
//   {"name", "one-line summary", &MakeNameSolver, /*rigid_by_default=*/true, /*bridge_by_default=*/false},
// where the factory has the signature SolverFactory below, parses its own
// options from the parameter map with ParamReader (unknown keys are an error
// naming the key), validates them (Options::Validate()) and returns the solver.
//
// Parameters are strings "key=value" so the command line can pass them
// straight through (`--param lambda=0.5 --param max_iterations=300`). Three
// keys are generic, handled by MakeSolver for every solver, and never reach
// the factory:
//   rigid=0|1           wrap in the rigid-normalization decorator
//                       (rigid_normalization.h); default per solver (table).
//   bones=0|1           wrap in the bone-length decorator (bone_length.h),
//                       skeleton from the problem or estimated; default 0.
//   trajectory_frames=l solve on the trajectory representation (survey
//                       Sec. 3.2, segments of l frames as columns;
//                       trajectory.h); default 0 = off.
//   bridge=0|1          wrap in the gap-bridge decorator (gap_bridge.h: the
//                       fill corrected by the model's own error next to each
//                       gap, bridge_frames / bridge_decay_frames / bridge_keep /
//                       bridge_min_visible); default per solver (table).
// Decorators nest as bridge( rigid( bones( trajectory( solver )))).
//
// Thread safety: the table is immutable; MakeSolver may be called from any
// thread.
#ifndef MEND_STREAMING_SOLVERS_REGISTRY_H_
#define MEND_STREAMING_SOLVERS_REGISTRY_H_

#include <map>
#include <memory>
#include <set>
#include <utility>
#include <string>
#include <vector>

#include "streaming/solvers/window_solver.h"
#include "streaming/status.h"

namespace mend::streaming::solvers {

using SolverParams = std::map<std::string, std::string>;

// Parses "key=value" (for command lines). "key" alone means "key=1".
Status ParseSolverParam(const std::string& text, SolverParams* params);

using SolverFactory = Result<std::unique_ptr<WindowSolver>> (*)(const SolverParams& params);

struct SolverInfo {
  std::string name;
  std::string summary;
  bool rigid_by_default = false;
};

// All registered solvers in table order (baselines first).
std::vector<SolverInfo> ListSolvers();

// Makes solver `name` with `params` (see above). NotFound for an unknown name
// (the message lists the known ones), InvalidArgument for a bad parameter.
Result<std::unique_ptr<WindowSolver>> MakeSolver(const std::string& name,
                                                 const SolverParams& params = {});

// Reads typed values out of a SolverParams map and remembers which keys were
// used, so Finish() can reject unknown ones. Each Read leaves *value unchanged
// when the key is absent (so the Options default stands).
class ParamReader {
 public:
  ParamReader(std::string solver, const SolverParams& params) : solver_(std::move(solver)), params_(params) {}
  void Read(const std::string& key, double* value);
  void Read(const std::string& key, int* value);
  void Read(const std::string& key, bool* value);  // 0/1/true/false/on/off
  void Read(const std::string& key, std::string* value);
  // OK, or InvalidArgument naming the first malformed or unknown key.
  Status Finish() const;

 private:
  const std::string* Find(const std::string& key);
  std::string solver_;
  const SolverParams& params_;
  std::set<std::string> used_;
  std::string error_;
};

}  // namespace mend::streaming::solvers

#endif  // MEND_STREAMING_SOLVERS_REGISTRY_H_
