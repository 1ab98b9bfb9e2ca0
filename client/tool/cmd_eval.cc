// mend eval: cut simulated occlusions into a complete recording, fill them,
// and report accuracy against the original next to interpolation baselines.
//
//   mend eval FILE [--protocol short|long|burst|edge|flicker|all] [--seeds N]
//                  [--first-seed S] [--method stream|local|global|hold|NAME|all[,..]]
//                  [--lookahead-ms MS] [--window-ms MS] [--baselines linear,spline]
//                  [--json] [--markdown] [--keep-unlabelled]
//
// `stream` (= local) runs the per-frame engine exactly as mendd does (same
// options from the same milliseconds); `global` and `hold` are the engine's
// comparison modes; any other name is a window solver from the registry run
// offline on the whole recording. Figures per (protocol, method) are the mean
// over seeds of each seed's figure (see streaming/metrics.h for definitions).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "client/motion_io.h"
#include "client/tool/command.h"
#include "client/tool/round_trip.h"
#include "client/tool/tool_util.h"
#include "streaming/metrics.h"
#include "streaming/occlusion.h"
#include "streaming/session.h"
#include "streaming/session_timing.h"
#include "streaming/solvers/registry.h"

namespace mend::tool {
namespace {

using streaming::FillAccuracy;
using streaming::Motion;

struct Row {
  std::string protocol, method;
  int seeds = 0;
  double mean = 0, rmse = 0, p95 = 0, max = 0, jump = 0, bone = 0, coverage = 0, seconds = 0;
  int64_t cut = 0, unrecoverable = 0;
  int coverage_n = 0;
  bool failed = false;
  std::string note;
};

std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

bool IsEngineMethod(const std::string& m) {
  return m == "stream" || m == "local" || m == "global" || m == "hold";
}

void Accumulate(Row* row, const FillAccuracy& a, double seconds) {
  row->seeds++;
  row->mean += a.mean_mm;
  row->rmse += a.rmse_mm;
  row->p95 += a.p95_mm;
  row->max = std::max(row->max, a.max_mm);
  row->jump += a.jump_mean_mm;
  row->bone += a.bone_dev_mean_mm;
  row->cut += a.cut_marker_frames;
  row->unrecoverable += a.unrecoverable;
  row->seconds += seconds;
  if (a.estimate_coverage >= 0) {
    row->coverage += a.estimate_coverage;
    row->coverage_n++;
  }
}

void Finish(Row* row) {
  if (row->seeds == 0) return;
  const double n = row->seeds;
  row->mean /= n;
  row->rmse /= n;
  row->p95 /= n;
  row->jump /= n;
  row->bone /= n;
  row->seconds /= n;
  if (row->coverage_n) row->coverage /= row->coverage_n;
}

// The cut recording sent through a running mendd (--via INGEST --subscribe
// PUBLISH) as one stream, at `speed` times its rate (0: as fast as the daemon
// takes it), and the repaired stream as it comes back: what a live consumer
// gets, with the daemon's own options (its lookahead, window and late-solve
// policy, not this command's). Faster than real time, window solves that the
// daemon adopts on arrival come back later in the stream than live, so the
// figures are worse unless mendd runs with --late-solves wait. Counters stay
// zero.
Result<streaming::StreamFillResult> FillThroughDaemon(const Motion& input, const std::string& ingest,
                                                      const std::string& publish,
                                                      const client::CurveKeys& curve, double speed, int run) {
  streaming::StreamInfo info;
  info.stream_id = "eval-" + std::to_string(getpid()) + "-" + std::to_string(run);
  info.labels = input.labels;
  info.rate_hz = input.rate_hz;
  info.skeleton = input.skeleton;
  info.source = "mend eval";
  RoundTripOptions options;
  options.ingest = ingest;
  options.publish = publish;
  options.curve = curve;
  options.pace_hz = speed > 0 ? input.rate_hz * speed : 0.0;
  options.max_in_flight = 1000;
  auto trip = RoundTrip::Open(info, options);
  if (!trip.ok()) return trip.status();

  const int frames = input.frame_count(), markers = input.marker_count();
  streaming::StreamFillResult out;
  out.motion = input;
  out.states.assign(static_cast<size_t>(frames),
                    std::vector<streaming::MarkerState>(static_cast<size_t>(markers),
                                                        streaming::MarkerState::kUnrecoverable));
  out.error_mm = Eigen::MatrixXf::Zero(frames, markers);
  bool out_of_order = false;
  int64_t next = 0, stored = 0;
  (*trip)->StartSending(frames, [&input](int64_t i) { return input.FrameAt(static_cast<int>(i)); });
  const Status received = (*trip)->ReceiveUntilEnd([&](const client::PublishEvent& event) {
    const auto* f = event.frame();
    if (!f) return;
    const auto& rf = f->frame;
    const int64_t n = static_cast<int64_t>(rf.input.sequence);
    if (n != next) out_of_order = true;
    next = n + 1;
    if (n < 0 || n >= frames || rf.position_mm.size() != 3 * markers ||
        static_cast<int>(rf.state.size()) != markers || rf.error_mm.size() != markers)
      return;
    out.motion.position_mm.row(n) = rf.position_mm.transpose();
    out.states[static_cast<size_t>(n)] = rf.state;
    out.error_mm.row(n) = rf.error_mm.transpose();
    ++stored;
  });
  if (!received.ok()) return received;
  if (stored != frames || out_of_order)
    return Status::Internal("mendd published " + std::to_string(stored) + " of " + std::to_string(frames) +
                            " frames" + (out_of_order ? ", out of order" : "") +
                            ((*trip)->ended() ? "" : ", no end"));
  return out;
}

int RunEval(const Args& args) {
  if (args.Has("help") || args.positional().size() != 1) {
    std::fprintf(args.Has("help") ? stdout : stderr,
                 "usage: mend eval FILE [--protocol NAME|all] [--seeds N] [--first-seed S]\n"
                 "                 [--method stream|global|hold|NAME|all[,...]] [--lookahead-ms MS]\n"
                 "                 [--window-ms MS] [--baselines linear,spline] [--json] [--markdown]\n"
                 "                 [--keep-unlabelled] [--param KEY=VALUE[,...]]\n"
                 "                 [--via INGEST --subscribe PUBLISH [--speed X] [--curve-server-key F --curve-key F]]\n"
                 "  --param K=V,...  parameters for every window solver run (e.g. bridge=1,rigid=0)\n"
                 "  --via EP         run `stream` through the mendd at ingest endpoint EP (its repaired\n"
                 "                   stream read from --subscribe EP), with the daemon's own lookahead\n"
                 "                   and window; --lookahead-ms, --window-ms and --set do not apply to it\n"
                 "  --speed X        with --via: send at X times the recording's rate (default 1, live;\n"
                 "                   0 = as fast as mendd takes it: give mendd --late-solves wait then)\n"
                 "  --verbose        per run (protocol, seed, method) on stderr: the 4 markers filled\n"
                 "                   worst, and for `stream` the engine's counters\n"
                 "  --trace LABEL    with --verbose, `stream`: every cut frame of the markers whose label\n"
                 "                   contains LABEL (state, error, the engine's error estimate)\n"
                 "  --set K=V,...    engine options for `stream` (SessionOptions fields; see cmd_eval.cc)\n");
    return args.Has("help") ? 0 : 2;
  }
  auto unknown = args.Unknown({"protocol", "seeds", "first-seed", "method", "lookahead-ms", "window-ms",
                               "baselines", "json", "markdown", "keep-unlabelled", "verbose", "set", "trace",
                               "param", "via", "subscribe", "speed", "curve-server-key", "curve-key"});
  if (!unknown.empty()) {
    std::fprintf(stderr, "mend eval: unknown flag %s\n", unknown[0].c_str());
    return 2;
  }
  std::string error;
  const int seeds = static_cast<int>(args.GetInt("seeds", 3, &error));
  const int first_seed = static_cast<int>(args.GetInt("first-seed", 1, &error));
  streaming::SessionTiming timing;
  timing.lookahead_ms = args.GetDouble("lookahead-ms", 250.0, &error);
  timing.window_ms = args.GetDouble("window-ms", timing.window_ms, &error);
  if (!error.empty() || seeds < 1) {
    std::fprintf(stderr, "mend eval: %s\n", error.empty() ? "--seeds must be >= 1" : error.c_str());
    return 2;
  }

  const std::string path = args.positional()[0];
  auto loaded = client::ReadMotion(path);
  if (!loaded.ok()) {
    std::fprintf(stderr, "mend eval: %s\n", loaded.status().message().c_str());
    return 1;
  }
  Motion truth = std::move(*loaded);
  if (!args.Has("keep-unlabelled")) client::DropUnlabelledChannels(&truth);

  std::vector<streaming::OcclusionProtocol> protocols;
  const std::string protocol_arg = args.GetOr("protocol", "all");
  if (protocol_arg == "all") {
    protocols = streaming::AllOcclusionProtocols();
  } else {
    for (const auto& name : Split(protocol_arg)) {
      auto p = streaming::ParseOcclusionProtocol(name);
      if (!p.ok()) {
        std::fprintf(stderr, "mend eval: %s\n", p.status().message().c_str());
        return 2;
      }
      protocols.push_back(*p);
    }
  }
  std::vector<std::string> methods;
  for (const auto& m : Split(args.GetOr("method", "stream"))) {
    if (m == "all") {
      for (const char* e : {"stream", "global"}) methods.push_back(e);
      for (const auto& info : streaming::solvers::ListSolvers()) methods.push_back(info.name);
    } else {
      methods.push_back(m);
    }
  }
  for (const auto& b : Split(args.GetOr("baselines", "linear,spline")))
    if (std::find(methods.begin(), methods.end(), b) == methods.end()) methods.push_back(b);

  auto options = streaming::SessionOptionsFromTiming(truth.rate_hz, timing);
  if (!options.ok()) {
    std::fprintf(stderr, "mend eval: %s\n", options.status().message().c_str());
    return 2;
  }
  streaming::solvers::SolverParams solver_params;
  for (const auto& item : Split(args.GetOr("param", ""))) {
    if (Status s = streaming::solvers::ParseSolverParam(item, &solver_params); !s.ok()) {
      std::fprintf(stderr, "mend eval: --param: %s\n", s.message().c_str());
      return 2;
    }
  }
  // Engine knobs for experiments: --set neighbours=6,ridge=1e-4 ...
  for (const auto& kv : Split(args.GetOr("set", ""))) {
    const auto eq = kv.find('=');
    const std::string key = kv.substr(0, eq);
    const double v = eq == std::string::npos ? 1.0 : std::atof(kv.substr(eq + 1).c_str());
    if (key == "neighbours") options->neighbours = static_cast<int>(v);
    else if (key == "carry_neighbours") options->carry_neighbours = static_cast<int>(v);
    else if (key == "sight_proximity_weight") options->sight_proximity_weight = v;
    else if (key == "nested_models") options->nested_models = static_cast<int>(v);
    else if (key == "proximity_weight") options->proximity_weight = v;
    else if (key == "temporal_scale_frames") options->temporal_scale_frames = v;
    else if (key == "training_frames") options->training_frames = static_cast<int>(v);
    else if (key == "ridge") options->ridge = v;
    else if (key == "ridge_noise_mm") options->ridge_noise_mm = v;
    else if (key == "offset_decay_frames") options->offset_decay_frames = v;
    else if (key == "bridge_hermite_frames") options->bridge_hermite_frames = v;
    else if (key == "bridge_step_frames") options->bridge_step_frames = static_cast<int>(v);
    else if (key == "bridge_span_difficulty") options->bridge_span_difficulty = v != 0;
    else if (key == "bridge_carry_frames") options->bridge_carry_frames = static_cast<int>(v);
    else if (key == "max_fits_per_frame") options->max_fits_per_frame = static_cast<int>(v);
    else if (key == "max_refits_per_frame") options->max_refits_per_frame = static_cast<int>(v);
    else if (key == "max_quick_fits_per_frame") options->max_quick_fits_per_frame = static_cast<int>(v);
    else if (key == "quick_fit_frames") options->quick_fit_frames = static_cast<int>(v);
    else if (key == "fit_ahead_below") options->fit_ahead_below = static_cast<int>(v);
    else if (key == "bridge_without_fit_frames") options->bridge_without_fit_frames = static_cast<int>(v);
    else if (key == "short_gap_fit_frames") options->short_gap_fit_frames = static_cast<int>(v);
    else if (key == "causal_gap_fit_frames") options->causal_gap_fit_frames = static_cast<int>(v);
    else if (key == "pose_bandwidth") options->pose_bandwidth = v;
    else if (key == "pose_bandwidth_narrow") options->pose_bandwidth_narrow = v;
    else if (key == "pose_min_effective_frames") options->pose_min_effective_frames = v;
    else if (key == "refit_interval_frames") options->refit_interval_frames = static_cast<int>(v);
    else if (key == "max_rank") options->max_rank = static_cast<int>(v);
    else if (key == "energy_kept") options->energy_kept = v;
    else if (key == "grouse_step") options->grouse_step = v;
    else if (key == "solve_max_iterations") options->solve_max_iterations = static_cast<int>(v);
    else if (key == "solve_interval_frames") options->solve_interval_frames = static_cast<int>(v);
    else {
      std::fprintf(stderr, "mend eval: --set: unknown engine option '%s'\n", key.c_str());
      return 2;
    }
  }
  if (Status s = options->Validate(); !s.ok()) {
    std::fprintf(stderr, "mend eval: %s\n", s.message().c_str());
    return 2;
  }
  const auto bones = truth.skeleton.empty() ? streaming::EstimateRigidPairs(truth) : truth.skeleton;
  const bool via = args.Has("via");
  if (via != args.Has("subscribe")) {
    std::fprintf(stderr, "mend eval: --via INGEST and --subscribe PUBLISH go together\n");
    return 2;
  }
  if (via)
    for (const auto& m : methods)
      if (m == "global" || m == "hold") {
        std::fprintf(stderr, "mend eval: --via runs the daemon's engine (`stream`); %s is in-process only\n",
                     m.c_str());
        return 2;
      }
  auto curve = CurveKeysFromArgs(args);
  if (!curve.ok()) {
    std::fprintf(stderr, "mend eval: %s\n", curve.status().ToString().c_str());
    return 2;
  }
  int via_runs = 0;
  const double speed = args.GetDouble("speed", 1.0, &error);
  if (!error.empty() || !(speed >= 0) || !std::isfinite(speed)) {
    std::fprintf(stderr, "mend eval: --speed must be a number >= 0\n");
    return 2;
  }

  std::map<std::pair<int, int>, Row> rows;  // (protocol index, method index)
  for (size_t pi = 0; pi < protocols.size(); ++pi) {
    for (int seed = first_seed; seed < first_seed + seeds; ++seed) {
      auto cut = streaming::CutOcclusions(truth.observed, truth.rate_hz, protocols[pi], seed);
      if (!cut.ok()) {
        std::fprintf(stderr, "mend eval: %s\n", cut.status().message().c_str());
        return 1;
      }
      Motion input = truth;
      input.observed = *cut;
      for (int f = 0; f < input.frame_count(); ++f)
        for (int m = 0; m < input.marker_count(); ++m)
          if (!input.observed(f, m)) input.position_mm.block<1, 3>(f, 3 * m).setZero();
      // --verbose: the 4 markers a method filled worst, by mean error over
      // their cut frames (those it could fill: not in *unrec).
      const auto print_worst = [&](const Eigen::MatrixXd& filled, const streaming::Mask* unrec) {
        std::vector<std::pair<double, int>> per;
        for (int m = 0; m < input.marker_count(); ++m) {
          double sum = 0;
          int n = 0;
          for (int f = 0; f < input.frame_count(); ++f) {
            if (!truth.observed(f, m) || input.observed(f, m) || (unrec && (*unrec)(f, m))) continue;
            sum += (filled.block<1, 3>(f, 3 * m) - truth.position_mm.block<1, 3>(f, 3 * m)).norm();
            ++n;
          }
          if (n) per.push_back({sum / n, m});
        }
        std::sort(per.rbegin(), per.rend());
        for (size_t i = 0; i < std::min<size_t>(4, per.size()); ++i)
          std::fprintf(stderr, "    worst %s: %.1f mm\n", truth.labels[per[i].second].c_str(), per[i].first);
      };
      for (size_t mi = 0; mi < methods.size(); ++mi) {
        Row& row = rows[{static_cast<int>(pi), static_cast<int>(mi)}];
        row.protocol = streaming::OcclusionProtocolName(protocols[pi]);
        row.method = methods[mi];
        const auto start = std::chrono::steady_clock::now();
        if (IsEngineMethod(methods[mi])) {
          streaming::SessionOptions o = *options;
          o.method = methods[mi] == "global" ? streaming::SessionMethod::kGlobal
                     : methods[mi] == "hold" ? streaming::SessionMethod::kHold
                                             : streaming::SessionMethod::kLocal;
          auto filled = via ? FillThroughDaemon(input, *args.Get("via"), *args.Get("subscribe"), *curve, speed, ++via_runs)
                            : streaming::FillByStreaming(input, o);
          const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
          if (!filled.ok()) {
            row.failed = true;
            row.note = filled.status().message();
            continue;
          }
          // Scored as a user gets them: float32, as mendd publishes them and
          // `mend fill` writes them (so --via and in process agree to the bit).
          if (!via) filled->motion.position_mm = filled->motion.position_mm.cast<float>().cast<double>();
          streaming::Mask unrec = streaming::Mask::Constant(input.frame_count(), input.marker_count(), false);
          for (int f = 0; f < input.frame_count(); ++f)
            for (int m = 0; m < input.marker_count(); ++m)
              unrec(f, m) = filled->states[f][m] == streaming::MarkerState::kUnrecoverable;
          Accumulate(&row, streaming::MeasureFill(truth, input.observed, filled->motion.position_mm, bones, &unrec,
                                                  &filled->error_mm),
                     secs);
          if (args.Has("verbose")) {
            const auto& c = filled->counters;
            std::fprintf(stderr,
                         "  %s seed %d %s: local %llu global %llu carry %llu filled %llu predicted %llu "
                         "unrecoverable %llu solves %llu (late %llu, not converged %llu) rank %d\n",
                         row.protocol.c_str(), seed, row.method.c_str(), (unsigned long long)c.local_fills,
                         (unsigned long long)c.global_fills, (unsigned long long)c.hold_fills,
                         (unsigned long long)c.marker_filled, (unsigned long long)c.marker_predicted,
                         (unsigned long long)c.marker_unrecoverable, (unsigned long long)c.solves_adopted,
                         (unsigned long long)c.solves_late, (unsigned long long)c.solves_not_converged,
                         c.current_rank);
            const std::string trace = args.GetOr("trace", "");
            for (int m = 0; m < input.marker_count() && !trace.empty(); ++m) {
              if (truth.labels[m].find(trace) == std::string::npos) continue;
              for (int f = 0; f < input.frame_count(); ++f) {
                if (!truth.observed(f, m) || input.observed(f, m)) continue;
                std::fprintf(stderr, "    trace %s f%d %s err %.1f est %.1f\n", truth.labels[m].c_str(), f,
                             streaming::MarkerStateName(filled->states[f][m]),
                             (filled->motion.position_mm.block<1, 3>(f, 3 * m) - truth.position_mm.block<1, 3>(f, 3 * m)).norm(),
                             filled->error_mm(f, m));
              }
            }
            print_worst(filled->motion.position_mm, &unrec);
          }
        } else {
          auto solver = streaming::solvers::MakeSolver(methods[mi], solver_params);
          if (!solver.ok()) {
            std::fprintf(stderr, "mend eval: %s\n", solver.status().message().c_str());
            return 2;
          }
          streaming::solvers::WindowProblem problem(input.position_mm, input.observed);
          auto solved = (*solver)->Solve(problem);
          const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
          if (!solved.ok()) {
            row.failed = true;
            row.note = solved.status().message();
            continue;
          }
          if (solved->summary.fallback_used) row.note = "fallback: " + solved->summary.notes;
          Accumulate(&row, streaming::MeasureFill(truth, input.observed, solved->completed_mm, bones), secs);
          if (args.Has("verbose")) {
            std::fprintf(stderr, "  %s seed %d %s:\n", row.protocol.c_str(), seed, row.method.c_str());
            print_worst(solved->completed_mm, nullptr);
          }
        }
      }
    }
  }
  for (auto& [k, row] : rows) Finish(&row);

  const int lookahead_frames = streaming::FramesForMilliseconds(timing.lookahead_ms, truth.rate_hz);
  if (args.Has("json")) {
    std::printf("{\"file\":\"%s\",\"frames\":%d,\"rate_hz\":%.6g,\"markers\":%d,\"lookahead_ms\":%.6g,"
                "\"lookahead_frames\":%d,\"seeds\":%d,\"first_seed\":%d,\"via\":%s,\"results\":[",
                path.c_str(), truth.frame_count(), truth.rate_hz, truth.marker_count(), timing.lookahead_ms,
                lookahead_frames, seeds, first_seed, via ? JsonString(*args.Get("via")).c_str() : "null");
    bool first = true;
    for (const auto& [k, r] : rows) {
      std::printf("%s{\"protocol\":\"%s\",\"method\":\"%s\",\"failed\":%s,\"mean_mm\":%.4f,\"rmse_mm\":%.4f,"
                  "\"p95_mm\":%.4f,\"max_mm\":%.4f,\"jump_mm\":%.4f,\"bone_dev_mm\":%.4f,\"cut_marker_frames\":%lld,"
                  "\"unrecoverable\":%lld,\"estimate_coverage\":%.4f,\"seconds\":%.4f}",
                  first ? "" : ",", r.protocol.c_str(), r.method.c_str(), r.failed ? "true" : "false", r.mean,
                  r.rmse, r.p95, r.max, r.jump, r.bone, static_cast<long long>(r.cut),
                  static_cast<long long>(r.unrecoverable), r.coverage_n ? r.coverage : -1.0, r.seconds);
      first = false;
    }
    std::printf("]}\n");
    return 0;
  }
  if (args.Has("markdown")) {
    std::printf("| method |");
    for (auto p : protocols) std::printf(" %s |", streaming::OcclusionProtocolName(p));
    std::printf(" time/run (s) |\n|---|");
    for (size_t i = 0; i < protocols.size(); ++i) std::printf("---|");
    std::printf("---|\n");
    for (size_t mi = 0; mi < methods.size(); ++mi) {
      std::printf("| %s |", methods[mi].c_str());
      double secs = 0;
      for (size_t pi = 0; pi < protocols.size(); ++pi) {
        const Row& r = rows[{static_cast<int>(pi), static_cast<int>(mi)}];
        if (r.failed || r.seeds == 0) {
          std::printf(" fails |");
        } else {
          std::printf(" %.1f |", r.mean);
        }
        secs = std::max(secs, r.seconds);
      }
      std::printf(" %.2f |\n", secs);
    }
    return 0;
  }
  std::printf("%s: %d frames, %.6g Hz, %d markers; lookahead %.6g ms (%d frames); seeds %d..%d\n", path.c_str(),
              truth.frame_count(), truth.rate_hz, truth.marker_count(), timing.lookahead_ms, lookahead_frames,
              first_seed, first_seed + seeds - 1);
  if (via)
    std::printf("stream: through the mendd at %s (its own lookahead and window), sent at %s\n",
                args.Get("via")->c_str(), speed > 0 ? (JsonNumber(speed) + "x real time").c_str() : "full speed");
  std::printf("%-8s %-22s %8s %8s %8s %8s %7s %7s %6s %6s %8s\n", "protocol", "method", "mean_mm", "rmse_mm",
              "p95_mm", "max_mm", "jump", "bone", "unrec", "cover", "time_s");
  for (const auto& [k, r] : rows) {
    if (r.failed) {
      std::printf("%-8s %-22s failed: %s\n", r.protocol.c_str(), r.method.c_str(), r.note.c_str());
      continue;
    }
    std::printf("%-8s %-22s %8.2f %8.2f %8.2f %8.1f %7.2f %7.2f %6lld %6s %8.3f%s%s\n", r.protocol.c_str(),
                r.method.c_str(), r.mean, r.rmse, r.p95, r.max, r.jump, r.bone,
                static_cast<long long>(r.unrecoverable),
                r.coverage_n ? (std::to_string(static_cast<int>(100 * r.coverage)) + "%").c_str() : "-",
                r.seconds, r.note.empty() ? "" : "  ", r.note.c_str());
  }
  return 0;
}

}  // namespace

MEND_COMMAND(eval, "cut simulated occlusions into a recording and measure the fill against the truth", RunEval,
             "json", "markdown", "keep-unlabelled", "verbose");

}  // namespace mend::tool
