// `mend status --control ENDPOINT`: what a running mendd is doing.
#include <cstdio>
#include <string>

#include "client/control_client.h"
#include "client/tool/command.h"
#include "client/tool/tool_util.h"

namespace mend::tool {
namespace {

const char* kUsage =
    "usage: mend status --control ENDPOINT [--stream ID] [--timeout-ms N] [--json]\n"
    "\n"
    "Asks mendd for its statistics: per stream frames in/out/pending, fills, rejects by\n"
    "cause, sequence gaps, deadline misses, the latency mendd adds (publish - receive,\n"
    "p50/p99/p99.9/max), model rank and window solves; plus the rejects no stream owns.\n"
    "\n"
    "  --control ENDPOINT  mendd's control endpoint, e.g. tcp://127.0.0.1:7003\n"
    "  --stream ID         one stream only\n"
    "  --timeout-ms N      how long to wait for mendd (default 2000)\n"
    "  --json              one JSON object\n";

int Fail(const std::string& message, int code = 1) {
  std::fprintf(stderr, "mend status: %s\n", message.c_str());
  return code;
}

std::string RejectsJson(const google::protobuf::RepeatedPtrField<mend::v1::RejectCount>& rejects) {
  std::string j = "{";
  for (int i = 0; i < rejects.size(); ++i)
    j += (i ? "," : "") + JsonString(rejects[i].cause()) + ":" + std::to_string(rejects[i].count());
  return j + "}";
}

std::string RejectsText(const google::protobuf::RepeatedPtrField<mend::v1::RejectCount>& rejects) {
  if (rejects.empty()) return "none";
  std::string t;
  for (int i = 0; i < rejects.size(); ++i)
    t += (i ? ", " : "") + rejects[i].cause() + " " + std::to_string(rejects[i].count());
  return t;
}

std::string LatencyJson(const mend::v1::LatencySummary& l) {
  return "{\"count\":" + std::to_string(l.count()) + ",\"p50_us\":" + JsonNumber(l.p50_ns() / 1e3) +
         ",\"p99_us\":" + JsonNumber(l.p99_ns() / 1e3) + ",\"p999_us\":" +
         JsonNumber(l.p999_ns() / 1e3) + ",\"max_us\":" + JsonNumber(l.max_ns() / 1e3) + "}";
}

int RunStatus(const Args& args) {
  if (args.Has("help")) {
    std::fputs(kUsage, stdout);
    std::fputs(kCurveFlagsUsage, stdout);
    return 0;
  }
  const auto unknown =
      args.Unknown({"control", "stream", "timeout-ms", "json", "curve-server-key", "curve-key"});
  if (!unknown.empty()) return Fail("unknown flag " + unknown[0] + "\n\n" + kUsage, 2);
  const auto endpoint = args.Get("control");
  if (!endpoint || endpoint->empty()) return Fail("--control ENDPOINT is required", 2);
  std::string error;
  const long long timeout_ms = args.GetInt("timeout-ms", 2000, &error);
  if (!error.empty()) return Fail(error, 2);
  if (timeout_ms <= 0) return Fail("--timeout-ms must be > 0", 2);
  client::ControlClientOptions options;
  options.timeout = std::chrono::milliseconds(timeout_ms);
  auto curve = CurveKeysFromArgs(args);
  if (!curve.ok()) return Fail(curve.status().ToString(), 2);
  options.curve = *curve;
  auto control = client::ControlClient::Connect(*endpoint, options);
  if (!control.ok()) return Fail(control.status().ToString());
  auto status = control->Status(args.GetOr("stream", ""));
  if (!status.ok()) return Fail(status.status().ToString());
  const auto& s = *status;

  if (args.Has("json")) {
    std::string j = "{\"version\":" + JsonString(s.version()) +
                    ",\"uptime_s\":" + JsonNumber(s.uptime_ns() / 1e9) +
                    ",\"messages_in\":" + std::to_string(s.messages_in()) +
                    ",\"memory_budget_bytes\":" + std::to_string(s.memory_budget_bytes()) +
                    ",\"memory_reserved_bytes\":" + std::to_string(s.memory_reserved_bytes()) +
                    ",\"memory_lingering_bytes\":" + std::to_string(s.memory_lingering_bytes()) +
                    ",\"frames_run_by_ingest\":" + std::to_string(s.frames_run_by_ingest()) +
                    ",\"ingest_takeovers\":" + std::to_string(s.ingest_takeovers()) +
                    ",\"rejects\":" + RejectsJson(s.rejects()) + ",\"streams\":[";
    for (int i = 0; i < s.streams_size(); ++i) {
      const auto& t = s.streams(i);
      j += std::string(i ? "," : "") + "{\"stream_id\":" + JsonString(t.stream_id()) +
           ",\"state\":" + JsonString(t.state()) + ",\"epoch\":" + std::to_string(t.epoch()) +
           ",\"markers\":" + std::to_string(t.markers()) + ",\"rate_hz\":" + JsonNumber(t.rate_hz()) +
           ",\"frames_in\":" + std::to_string(t.frames_in()) +
           ",\"frames_out\":" + std::to_string(t.frames_out()) +
           ",\"frames_pending\":" + std::to_string(t.frames_pending()) +
           ",\"markers_filled\":" + std::to_string(t.markers_filled()) +
           ",\"markers_predicted\":" + std::to_string(t.markers_predicted()) +
           ",\"markers_unrecoverable\":" + std::to_string(t.markers_unrecoverable()) +
           ",\"invalid_values\":" + std::to_string(t.invalid_values()) +
           ",\"sequence_gaps\":" + std::to_string(t.sequence_gaps()) +
           ",\"deadline_missed\":" + std::to_string(t.deadline_missed()) +
           ",\"rejects\":" + RejectsJson(t.rejects()) +
           ",\"added_latency\":" + LatencyJson(t.added_latency()) +
           ",\"release_latency\":" + LatencyJson(t.release_latency()) +
           ",\"model_rank\":" + std::to_string(t.model_rank()) +
           ",\"solves\":" + std::to_string(t.solves()) +
           ",\"prepared_fits\":" + std::to_string(t.prepared_fits()) +
           ",\"prepared_fits_taken\":" + std::to_string(t.prepared_fits_taken()) +
           ",\"prepared_return_fits\":" + std::to_string(t.prepared_return_fits()) +
           ",\"prepared_return_fits_taken\":" + std::to_string(t.prepared_return_fits_taken()) +
           ",\"warms\":" + std::to_string(t.warms()) +
           ",\"memory_bytes\":" + std::to_string(t.memory_bytes()) +
           ",\"queue_memory_bytes\":" + std::to_string(t.queue_memory_bytes()) +
           ",\"queue_bytes\":" + std::to_string(t.queue_bytes()) + "}";
    }
    j += "]}\n";
    std::fputs(j.c_str(), stdout);
    return 0;
  }
  std::printf("mendd %s, up %.1f s, %llu messages in; rejects without a stream: %s\n",
              s.version().c_str(), s.uptime_ns() / 1e9,
              static_cast<unsigned long long>(s.messages_in()), RejectsText(s.rejects()).c_str());
  std::printf("frames run by the ingest thread (their stream idle): %llu; ingest takeovers (a frame "
              "ran past --overload-wait-ms): %llu\n",
              static_cast<unsigned long long>(s.frames_run_by_ingest()),
              static_cast<unsigned long long>(s.ingest_takeovers()));
  std::printf("streams' memory: %.1f of %.1f MiB (--max-memory-mb)", s.memory_reserved_bytes() / 1048576.0,
              s.memory_budget_bytes() / 1048576.0);
  if (s.memory_lingering_bytes() > 0)
    std::printf(", %.1f of it held by window solves of ended streams until they finish",
                s.memory_lingering_bytes() / 1048576.0);
  std::printf("\n");
  if (s.streams_size() == 0) std::printf("no streams\n");
  for (const auto& t : s.streams()) {
    const auto& l = t.added_latency();
    std::printf("\nstream '%s' (%s, epoch %llu, %u markers at %g Hz)\n", t.stream_id().c_str(),
                t.state().c_str(), static_cast<unsigned long long>(t.epoch()), t.markers(), t.rate_hz());
    std::printf("  frames     in %llu, out %llu, pending %llu, sequence gaps %llu, deadline missed %llu\n",
                static_cast<unsigned long long>(t.frames_in()),
                static_cast<unsigned long long>(t.frames_out()),
                static_cast<unsigned long long>(t.frames_pending()),
                static_cast<unsigned long long>(t.sequence_gaps()),
                static_cast<unsigned long long>(t.deadline_missed()));
    std::printf("  markers    filled %llu, predicted %llu, unrecoverable %llu, invalid values %llu\n",
                static_cast<unsigned long long>(t.markers_filled()),
                static_cast<unsigned long long>(t.markers_predicted()),
                static_cast<unsigned long long>(t.markers_unrecoverable()),
                static_cast<unsigned long long>(t.invalid_values()));
    std::printf("  rejects    %s\n", RejectsText(t.rejects()).c_str());
    std::printf("  latency    added by mendd: p50 %.1f us, p99 %.1f us, p99.9 %.1f us, max %.1f us "
                "(n=%llu)\n",
                l.p50_ns() / 1e3, l.p99_ns() / 1e3, l.p999_ns() / 1e3, l.max_ns() / 1e3,
                static_cast<unsigned long long>(l.count()));
    const auto& r = t.release_latency();
    std::printf("             after the frame that released it (beyond the lookahead): p50 %.1f us, "
                "p99 %.1f us, p99.9 %.1f us, max %.1f us (n=%llu; the others an end, reset or shutdown "
                "released)\n",
                r.p50_ns() / 1e3, r.p99_ns() / 1e3, r.p999_ns() / 1e3, r.max_ns() / 1e3,
                static_cast<unsigned long long>(r.count()));
    std::printf("  model      global model rank %u (0 unless the method is global), %llu window solves; "
                "%llu local fits made between frames, %llu of them taken (and %llu for a gap's return on "
                "the next frame, %llu taken); %llu warms\n",
                t.model_rank(), static_cast<unsigned long long>(t.solves()),
                static_cast<unsigned long long>(t.prepared_fits()),
                static_cast<unsigned long long>(t.prepared_fits_taken()),
                static_cast<unsigned long long>(t.prepared_return_fits()),
                static_cast<unsigned long long>(t.prepared_return_fits_taken()),
                static_cast<unsigned long long>(t.warms()));
    std::printf("  memory     %.1f MiB of the budget (%.1f MiB of it for the queue; %.1f MiB queued now)\n",
                t.memory_bytes() / 1048576.0, t.queue_memory_bytes() / 1048576.0,
                t.queue_bytes() / 1048576.0);
  }
  return 0;
}

}  // namespace
}  // namespace mend::tool

MEND_COMMAND(status, "statistics of a running mendd", mend::tool::RunStatus, "json");
