// `mend record --from ENDPOINT --out FILE`: subscribes to mendd's publish
// endpoint and writes one repaired stream to a file when the stream ends.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "client/motion_io.h"
#include "client/subscriber.h"
#include "client/tool/command.h"
#include "client/tool/tool_util.h"
#include "streaming/metrics.h"

namespace mend::tool {
namespace {

using namespace std::chrono_literals;

const char* kUsage =
    "usage: mend record --from ENDPOINT --out FILE [--stream ID] [--states FILE.csv]\n"
    "                   [--timeout-ms N] [--truth FILE] [--json] [--quiet]\n"
    "\n"
    "Subscribes to mendd's publish endpoint and records one repaired stream, until\n"
    "mendd says it ended (end of stream, idle timeout or shutdown; a producer restart,\n"
    "\"new epoch\", continues into the new epoch). Then writes it to FILE (.c3d, .trc\n"
    "or .csv): every marker with a value (observed, filled or predicted) is written as\n"
    "a valid point, unrecoverable ones as missing.\n"
    "\n"
    "  --from ENDPOINT     mendd's publish endpoint, e.g. tcp://127.0.0.1:7002\n"
    "  --stream ID         the stream to record (default: the first one seen)\n"
    "  --out FILE          where to write it\n"
    "  --states FILE.csv   also write each frame's marker states and error estimates\n"
    "  --timeout-ms N      give up after N ms without a message of the stream (default\n"
    "                      0 = wait forever); what was received is still written, exit 1\n"
    "  --truth FILE        the complete original: print the accuracy of the markers mendd\n"
    "                      filled (frame i of the stream is frame i of FILE, looping)\n"
    "  --json              print the summary as one JSON object\n"
    "  --quiet             print nothing on success\n";

int Fail(const std::string& message, int code = 1) {
  std::fprintf(stderr, "mend record: %s\n", message.c_str());
  return code;
}

struct Recorded {
  streaming::RepairedFrame frame;
  uint64_t epoch = 0;
  int64_t daemon_added_ns = 0;     // publish - receive inside mendd
  int64_t release_ns = -1;         // publish - receive of the frame that released it; -1: an end did
  int64_t end_to_end_ns = 0;       // subscriber receive - producer send
  bool has_end_to_end = false;
};

Status WriteStates(const std::string& path, const std::vector<std::string>& labels,
                   const std::vector<Recorded>& frames) {
  std::ofstream out(path, std::ios::trunc);
  if (!out) return Status::IoError(path + ": cannot open for writing");
  out << "frame,epoch,sequence,capture_time_ns,deadline_missed";
  for (const auto& l : labels) out << "," << l;
  for (const auto& l : labels) out << "," << l << "_error_mm";
  out << "\n";
  for (size_t i = 0; i < frames.size(); ++i) {
    const auto& r = frames[i].frame;
    out << i << "," << frames[i].epoch << "," << r.input.sequence << "," << r.input.capture_time_ns
        << "," << (r.deadline_missed ? 1 : 0);
    for (auto s : r.state) out << "," << streaming::MarkerStateName(s);
    for (int m = 0; m < static_cast<int>(r.state.size()); ++m)
      out << "," << (r.error_mm.size() > m ? r.error_mm[m] : 0.0f);
    out << "\n";
  }
  if (!out) return Status::IoError(path + ": write failed");
  return Status::Ok();
}

int RunRecord(const Args& args) {
  if (args.Has("help")) {
    std::fputs(kUsage, stdout);
    std::fputs(kCurveFlagsUsage, stdout);
    return 0;
  }
  const auto unknown =
      args.Unknown({"from", "stream", "out", "states", "timeout-ms", "truth", "json", "quiet",
                    "curve-server-key", "curve-key"});
  if (!unknown.empty()) return Fail("unknown flag " + unknown[0] + "\n\n" + kUsage, 2);
  if (!args.positional().empty()) return Fail(std::string("unexpected argument\n\n") + kUsage, 2);
  const auto from = args.Get("from");
  const auto out_path = args.Get("out");
  if (!from || from->empty()) return Fail("--from ENDPOINT is required", 2);
  if (!out_path || out_path->empty()) return Fail("--out FILE is required", 2);
  if (auto f = client::MotionFormatForPath(*out_path); !f.ok()) return Fail(f.status().message(), 2);
  std::string error;
  const long long timeout_ms = args.GetInt("timeout-ms", 0, &error);
  if (!error.empty()) return Fail(error, 2);
  if (timeout_ms < 0) return Fail("--timeout-ms must be >= 0", 2);
  const bool json = args.Has("json");
  const bool quiet = args.Has("quiet");

  std::string stream_id = args.GetOr("stream", "");
  auto curve = CurveKeysFromArgs(args);
  if (!curve.ok()) return Fail(curve.status().ToString(), 2);
  client::SubscriberOptions sub_options;
  sub_options.curve = *curve;
  auto sub = client::Subscriber::Connect(*from, stream_id, sub_options);
  if (!sub.ok()) return Fail(sub.status().ToString());

  std::vector<std::string> labels;
  double rate_hz = 0;
  std::vector<Recorded> frames;
  std::string end_reason;
  uint64_t decode_errors = 0;
  auto last_message = std::chrono::steady_clock::now();
  client::PublishEvent event;
  bool timed_out = false;
  for (;;) {
    auto got = sub->ReceiveInto(200ms, &event);
    if (!got.ok()) {
      if (got.status().code() == StatusCode::kUnavailable) return Fail(got.status().ToString());
      ++decode_errors;
      continue;
    }
    const auto now = std::chrono::steady_clock::now();
    if (!*got) {
      if (timeout_ms > 0 && now - last_message > std::chrono::milliseconds(timeout_ms)) {
        timed_out = true;
        break;
      }
      continue;
    }
    if (stream_id.empty()) stream_id = event.topic;
    if (event.topic != stream_id) continue;
    last_message = now;
    if (const auto* d = event.description()) {
      labels = d->info.labels;
      rate_hz = d->info.rate_hz;
    } else if (const auto* f = event.frame()) {
      Recorded r;
      r.frame = f->frame;
      r.epoch = f->epoch;
      r.daemon_added_ns = f->timing.publish_time_ns - f->timing.receive_time_ns;
      if (f->timing.release_receive_time_ns > 0)
        r.release_ns = f->timing.publish_time_ns - f->timing.release_receive_time_ns;
      if (f->send_time_ns > 0) {
        r.end_to_end_ns = event.receive_time_ns - f->send_time_ns;
        r.has_end_to_end = true;
      }
      frames.push_back(std::move(r));
    } else if (const auto* e = event.ended()) {
      if (e->reason != "new epoch") {
        end_reason = e->reason;
        break;
      }
    }
  }
  if (frames.empty()) {
    return Fail(timed_out ? "no frame of " + (stream_id.empty() ? std::string("any stream") : "'" + stream_id + "'") +
                                " within " + std::to_string(timeout_ms) + " ms"
                          : "the stream ended without frames");
  }
  const int markers = static_cast<int>(frames.front().frame.state.size());
  const bool labels_known = static_cast<int>(labels.size()) == markers;
  if (!labels_known) {
    // Joined after the description: name the markers by position.
    labels.clear();
    for (int m = 0; m < markers; ++m) labels.push_back("M" + std::to_string(m + 1));
  }
  if (!(rate_hz > 0)) {
    const double span_s = double(frames.back().frame.input.capture_time_ns -
                                 frames.front().frame.input.capture_time_ns) / 1e9;
    rate_hz = frames.size() > 1 && span_s > 0 ? double(frames.size() - 1) / span_s : 100.0;
  }

  streaming::Motion motion;
  motion.labels = labels;
  motion.rate_hz = rate_hz;
  motion.Resize(static_cast<int>(frames.size()), markers);
  streaming::Mask input_observed = streaming::Mask::Constant(motion.frame_count(), markers, false);
  streaming::Mask unrecoverable = streaming::Mask::Constant(motion.frame_count(), markers, false);
  uint64_t counts[4] = {0, 0, 0, 0};
  uint64_t deadline_missed = 0;
  std::vector<int64_t> added, release, end_to_end;
  for (int i = 0; i < motion.frame_count(); ++i) {
    const auto& r = frames[size_t(i)].frame;
    if (static_cast<int>(r.state.size()) != markers)
      return Fail("the stream changed its marker count at frame " + std::to_string(i));
    for (int m = 0; m < markers; ++m) {
      const auto s = r.state[size_t(m)];
      ++counts[static_cast<int>(s)];
      input_observed(i, m) = s == streaming::MarkerState::kObserved;
      unrecoverable(i, m) = s == streaming::MarkerState::kUnrecoverable;
      if (s == streaming::MarkerState::kUnrecoverable) continue;
      motion.observed(i, m) = true;
      motion.position_mm.block<1, 3>(i, 3 * m) = r.position_mm.segment<3>(3 * m).transpose();
    }
    deadline_missed += r.deadline_missed;
    added.push_back(frames[size_t(i)].daemon_added_ns);
    if (frames[size_t(i)].release_ns >= 0) release.push_back(frames[size_t(i)].release_ns);
    if (frames[size_t(i)].has_end_to_end) end_to_end.push_back(frames[size_t(i)].end_to_end_ns);
  }
  if (Status s = client::WriteMotion(*out_path, motion); !s.ok()) return Fail(s.message());
  if (auto states = args.Get("states")) {
    if (Status s = WriteStates(*states, labels, frames); !s.ok()) return Fail(s.message());
  }

  std::string accuracy_text, accuracy_json;
  if (auto truth_path = args.Get("truth")) {
    auto truth_file = LoadRecording(*truth_path, /*keep_unlabelled=*/false);
    if (!truth_file.ok()) return Fail(truth_file.status().message());
    // Without the description (joined late) only the marker count can be checked.
    if (labels_known ? truth_file->labels != labels : truth_file->marker_count() != markers)
      return Fail("--truth " + *truth_path + " has other markers than the recorded stream");
    streaming::Motion truth;
    truth.labels = labels;
    truth.rate_hz = rate_hz;
    truth.Resize(motion.frame_count(), markers);
    for (int i = 0; i < motion.frame_count(); ++i) {
      const int f = static_cast<int>(frames[size_t(i)].frame.input.sequence %
                                     static_cast<uint64_t>(truth_file->frame_count()));
      truth.position_mm.row(i) = truth_file->position_mm.row(f);
      truth.observed.row(i) = truth_file->observed.row(f);
    }
    const auto a = streaming::MeasureFill(truth, input_observed, motion.position_mm, {},
                                          &unrecoverable);
    char buffer[512];
    std::snprintf(buffer, sizeof(buffer),
                  "accuracy on %lld filled marker-frames: mean %.2f mm, RMSE %.2f mm, p95 %.2f mm, "
                  "max %.2f mm, jump at gap ends %.2f mm (%lld unrecoverable)",
                  static_cast<long long>(a.scored_marker_frames), a.mean_mm, a.rmse_mm, a.p95_mm,
                  a.max_mm, a.jump_mean_mm, static_cast<long long>(a.unrecoverable));
    accuracy_text = buffer;
    accuracy_json = ",\"accuracy\":{\"cut_marker_frames\":" + std::to_string(a.cut_marker_frames) +
                    ",\"scored_marker_frames\":" + std::to_string(a.scored_marker_frames) +
                    ",\"unrecoverable\":" + std::to_string(a.unrecoverable) +
                    ",\"mean_mm\":" + JsonNumber(a.mean_mm) + ",\"rmse_mm\":" + JsonNumber(a.rmse_mm) +
                    ",\"p95_mm\":" + JsonNumber(a.p95_mm) + ",\"max_mm\":" + JsonNumber(a.max_mm) +
                    ",\"jump_mean_mm\":" + JsonNumber(a.jump_mean_mm) + "}";
  }

  const DurationSummary added_summary = Summarize(added);
  const DurationSummary release_summary = Summarize(release);
  const DurationSummary e2e_summary = Summarize(end_to_end);
  if (json) {
    std::string j = "{\"stream\":" + JsonString(stream_id) + ",\"out\":" + JsonString(*out_path) +
                    ",\"frames\":" + std::to_string(frames.size()) +
                    ",\"markers\":" + std::to_string(markers) +
                    ",\"ended\":" + JsonString(timed_out ? "timeout" : end_reason) +
                    ",\"observed\":" + std::to_string(counts[0]) +
                    ",\"filled\":" + std::to_string(counts[1]) +
                    ",\"predicted\":" + std::to_string(counts[2]) +
                    ",\"unrecoverable\":" + std::to_string(counts[3]) +
                    ",\"deadline_missed\":" + std::to_string(deadline_missed) +
                    ",\"decode_errors\":" + std::to_string(decode_errors) +
                    ",\"mendd_added_latency\":" + added_summary.Json() +
                    ",\"mendd_release_latency\":" + release_summary.Json() +
                    ",\"producer_to_subscriber_latency\":" + e2e_summary.Json() + accuracy_json + "}\n";
    std::fputs(j.c_str(), stdout);
  } else if (!quiet) {
    std::printf("recorded %zu frames of stream '%s' (%d markers) to %s; ended: %s\n", frames.size(),
                stream_id.c_str(), markers, out_path->c_str(), timed_out ? "timeout" : end_reason.c_str());
    std::printf("markers: %llu observed, %llu filled, %llu predicted, %llu unrecoverable; "
                "%llu frames past their compute budget\n",
                static_cast<unsigned long long>(counts[0]), static_cast<unsigned long long>(counts[1]),
                static_cast<unsigned long long>(counts[2]), static_cast<unsigned long long>(counts[3]),
                static_cast<unsigned long long>(deadline_missed));
    PrintAddedLatency(added_summary, release_summary, added.size());
    if (e2e_summary.count)
      std::printf("latency producer -> subscriber:             %s\n", e2e_summary.Text().c_str());
    if (!accuracy_text.empty()) std::printf("%s\n", accuracy_text.c_str());
  }
  if (timed_out) {
    std::fprintf(stderr, "mend record: the stream did not end within --timeout-ms %lld; wrote the %zu "
                         "frames received\n",
                 timeout_ms, frames.size());
    return 1;
  }
  return 0;
}

}  // namespace
}  // namespace mend::tool

MEND_COMMAND(record, "record a repaired stream from mendd to a file", mend::tool::RunRecord, "json",
             "quiet");
