// `mend fill IN OUT`: fills a recording offline, in process, no daemon.
// The default method is the most accurate offline one on the README's table
// (kDefaultFillMethod, the bridged local low-rank solver); `--method stream`
// runs exactly the per-frame engine mendd runs
// (streaming::FillByStreaming, same options from the same milliseconds, the
// same float32 values the wire carries), so its output equals a replay
// through mendd with the same lookahead whose window solves came back in time.
// Any other method is a window solver from the registry run on the whole
// recording at once.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "client/motion_io.h"
#include "client/tool/command.h"
#include "client/tool/tool_util.h"
#include "streaming/session.h"
#include "streaming/session_timing.h"
#include "streaming/solvers/registry.h"

namespace mend::tool {
namespace {

// The offline default: the best method on the README table (mend eval --method all).
constexpr const char* kDefaultFillMethod = "local_low_rank";

const char* kUsage =
    "usage: mend fill IN OUT [--method NAME] [--lookahead-ms N] [--window-ms N]\n"
    "                 [--param KEY=VALUE[,KEY=VALUE...]] [--states FILE.csv]\n"
    "                 [--keep-unlabelled] [--json]\n"
    "\n"
    "Fills the missing markers of IN (.c3d/.trc/.csv) and writes OUT, offline.\n"
    "\n"
    "  --method NAME       local_low_rank (default): the most accurate offline method on\n"
    "                      most protocols (README, Accuracy); stream: the per-frame engine\n"
    "                      mendd runs, output equal to a replay through mendd with the same\n"
    "                      --lookahead-ms (with --lookahead-ms 10000, gaps of seconds on a\n"
    "                      travelling body: 17.8 mm against 93.6 on the bundled recording);\n"
    "                      local, global, hold: the engine's own models;\n"
    "                      any other: a window solver (mend eval --method all lists them)\n"
    "  --lookahead-ms N    stream methods: frames of future context, in ms (default 0)\n"
    "  --window-ms N       stream methods: history the models learn from (default: mendd's)\n"
    "  --param K=V,...     window solvers: their parameters\n"
    "  --states FILE.csv   stream methods: also write each marker's state per frame\n"
    "  --keep-unlabelled   keep unlabelled '*N' channels (dropped by default)\n"
    "  --json              print the summary as one JSON object\n";

int Fail(const std::string& message, int code = 1) {
  std::fprintf(stderr, "mend fill: %s\n", message.c_str());
  return code;
}

// What the wire does to every value (proto/codec.h: float32 on the wire).
void NarrowToFloat(Eigen::MatrixXd* m) {
  *m = m->cast<float>().cast<double>();
}

int RunFill(const Args& args) {
  if (args.Has("help")) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  const auto unknown = args.Unknown(
      {"method", "lookahead-ms", "window-ms", "param", "states", "keep-unlabelled", "json"});
  if (!unknown.empty()) return Fail("unknown flag " + unknown[0] + "\n\n" + kUsage, 2);
  if (args.positional().size() != 2) return Fail(std::string("expected IN and OUT\n\n") + kUsage, 2);
  const std::string in_path = args.positional()[0];
  const std::string out_path = args.positional()[1];
  if (auto f = client::MotionFormatForPath(out_path); !f.ok()) return Fail(f.status().message(), 2);
  std::string error;
  streaming::SessionTiming timing;
  timing.lookahead_ms = args.GetDouble("lookahead-ms", 0.0, &error);
  timing.window_ms = args.GetDouble("window-ms", timing.window_ms, &error);
  if (!error.empty()) return Fail(error, 2);
  const std::string method = args.GetOr("method", kDefaultFillMethod);
  const bool engine = method == "stream" || method == "local" || method == "global" || method == "hold";
  if (!engine && (args.Has("lookahead-ms") || args.Has("window-ms") || args.Has("states")))
    return Fail("--lookahead-ms, --window-ms and --states are for the stream methods", 2);
  if (engine && args.Has("param")) return Fail("--param is for window solvers", 2);

  auto loaded = LoadRecording(in_path, args.Has("keep-unlabelled"));
  if (!loaded.ok()) return Fail(loaded.status().message());
  streaming::Motion motion = std::move(*loaded);
  NarrowToFloat(&motion.position_mm);
  const int64_t missing = (!motion.observed).count();

  streaming::Motion out;
  std::string summary_json, summary_text;
  const auto t0 = std::chrono::steady_clock::now();
  uint64_t counts[4] = {0, 0, 0, 0};
  if (engine) {
    timing.method = method == "stream" ? "local" : method;
    auto options = streaming::SessionOptionsFromTiming(motion.rate_hz, timing);
    if (!options.ok()) return Fail(options.status().message(), 2);
    auto filled = streaming::FillByStreaming(motion, *options);
    if (!filled.ok()) return Fail(filled.status().ToString());
    out = std::move(filled->motion);
    for (const auto& row : filled->states)
      for (auto s : row) ++counts[static_cast<int>(s)];
    if (auto states_path = args.Get("states")) {
      std::ofstream states(*states_path, std::ios::trunc);
      if (!states) return Fail(*states_path + ": cannot open for writing");
      states << "frame";
      for (const auto& l : out.labels) states << "," << l;
      states << "\n";
      for (size_t f = 0; f < filled->states.size(); ++f) {
        states << f;
        for (auto s : filled->states[f]) states << "," << streaming::MarkerStateName(s);
        states << "\n";
      }
    }
    const auto& c = filled->counters;
    summary_json = ",\"lookahead_frames\":" + std::to_string(options->lookahead_frames) +
                   ",\"window_frames\":" + std::to_string(options->window_frames) +
                   ",\"solves\":" + std::to_string(c.solves_adopted) +
                   ",\"rank\":" + std::to_string(c.current_rank);
    summary_text = "lookahead " + std::to_string(options->lookahead_frames) + " frames, window " +
                   std::to_string(options->window_frames) + " frames, " +
                   std::to_string(c.solves_adopted) + " window solves";
  } else {
    streaming::solvers::SolverParams params;
    if (auto p = args.Get("param")) {
      std::stringstream list(*p);
      std::string item;
      while (std::getline(list, item, ',')) {
        if (item.empty()) continue;
        if (Status s = streaming::solvers::ParseSolverParam(item, &params); !s.ok())
          return Fail(s.message(), 2);
      }
    }
    auto solver = streaming::solvers::MakeSolver(method, params);
    if (!solver.ok()) return Fail(solver.status().message(), 2);
    streaming::solvers::WindowProblem problem(motion.position_mm, motion.observed);
    problem.skeleton = motion.skeleton;
    auto solution = (*solver)->Solve(problem);
    if (!solution.ok()) return Fail(solution.status().ToString());
    out = motion;
    out.position_mm = solution->completed_mm;
    const bool no_data = solution->summary.termination == streaming::solvers::Termination::kNoData;
    for (int f = 0; f < out.frame_count(); ++f)
      for (int m = 0; m < out.marker_count(); ++m) {
        const bool was = motion.observed(f, m);
        out.observed(f, m) = was || !no_data;
        ++counts[was ? 0 : (no_data ? 3 : 1)];
      }
    const auto& s = solution->summary;
    summary_json = ",\"termination\":" + JsonString(streaming::solvers::TerminationName(s.termination)) +
                   ",\"iterations\":" + std::to_string(s.iterations) +
                   ",\"rank\":" + std::to_string(s.rank) +
                   ",\"fallback_used\":" + (s.fallback_used ? "true" : "false");
    summary_text = std::string(streaming::solvers::TerminationName(s.termination)) + " after " +
                   std::to_string(s.iterations) + " iterations, rank " + std::to_string(s.rank) +
                   (s.fallback_used ? " (fallback: interpolation)" : "");
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  NarrowToFloat(&out.position_mm);
  if (Status s = client::WriteMotion(out_path, out); !s.ok()) return Fail(s.message());

  if (args.Has("json")) {
    std::string j = "{\"in\":" + JsonString(in_path) + ",\"out\":" + JsonString(out_path) +
                    ",\"method\":" + JsonString(method) + ",\"frames\":" +
                    std::to_string(out.frame_count()) + ",\"markers\":" +
                    std::to_string(out.marker_count()) + ",\"missing_marker_frames\":" +
                    std::to_string(missing) + ",\"filled\":" + std::to_string(counts[1]) +
                    ",\"predicted\":" + std::to_string(counts[2]) + ",\"unrecoverable\":" +
                    std::to_string(counts[3]) + ",\"seconds\":" + JsonNumber(seconds) + summary_json +
                    "}\n";
    std::fputs(j.c_str(), stdout);
  } else {
    std::printf("filled %s -> %s with %s: %d frames, %d markers, %lld missing marker-frames "
                "(%llu filled, %llu predicted, %llu unrecoverable) in %.3f s; %s\n",
                in_path.c_str(), out_path.c_str(), method.c_str(), out.frame_count(),
                out.marker_count(), static_cast<long long>(missing),
                static_cast<unsigned long long>(counts[1]), static_cast<unsigned long long>(counts[2]),
                static_cast<unsigned long long>(counts[3]), seconds, summary_text.c_str());
  }
  return 0;
}

}  // namespace
}  // namespace mend::tool

MEND_COMMAND(fill, "fill the gaps of a recording offline (no daemon)", mend::tool::RunFill,
             "keep-unlabelled", "json");
