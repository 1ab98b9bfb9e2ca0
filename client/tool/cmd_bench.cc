// `mend bench FILE`: end-to-end latency through a real mendd on loopback.
// A producer thread sends the recording as a paced live stream, stamping each
// frame (send_time_ns); the main thread subscribes to the repaired stream and
// measures, per frame, the latency mendd adds (Timing.publish_time_ns -
// Timing.receive_time_ns, both mendd's clock; with a lookahead it includes
// the wait for the lookahead's frames), the latency after the frame whose
// arrival released it (publish_time_ns - Timing.release_receive_time_ns: what
// mendd adds beyond the lookahead), the producer-to-subscriber
// latency (subscriber receive - producer send, one host so one clock), and
// mendd's per-stage timings (decode, fill, encode).
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "client/control_client.h"
#include "client/tool/command.h"
#include "client/tool/round_trip.h"
#include "client/tool/tool_util.h"
#include "streaming/session_timing.h"

namespace mend::tool {
namespace {

using namespace std::chrono_literals;

const char* kUsage =
    "usage: mend bench FILE (--daemon-binary PATH | --via INGEST --subscribe PUBLISH [--control EP])\n"
    "                  [--rate HZ] [--markers N] [--frames N] [--lookahead-ms N] [--warmup N]\n"
    "                  [--occlude PROTOCOL --seed N] [--daemon-options NAME=VALUE[,NAME=VALUE...]] [--json]\n"
    "\n"
    "Measures the latency mendd adds, end to end on loopback: starts its own mendd\n"
    "(--daemon-binary, on free loopback ports) or uses a running one (--via), replays FILE\n"
    "as a live stream and subscribes to the repaired stream.\n"
    "\n"
    "  --rate HZ          frames per second sent (default: the recording's rate); 0 = as\n"
    "                     fast as mendd takes them (throughput), at most 5000 frames ahead\n"
    "                     of what has come back\n"
    "  --markers N        use N markers: the first N, or copies of the set shifted by 2 m\n"
    "                     when N is larger (default: the recording's)\n"
    "  --frames N         frames to send, looping the recording (default: its length)\n"
    "  --lookahead-ms N   mendd's lookahead (with --daemon-binary; default 0)\n"
    "  --warmup N         leave the first N frames out of the figures (default 0)\n"
    "  --occlude PROTOCOL cut simulated occlusions first (short, long, burst, edge,\n"
    "                     flicker; --seed N, default 1), so mendd has gaps to fill\n"
    "  --daemon-options L more mendd settings (with --daemon-binary), e.g.\n"
    "                     frame-threads-nice=-10,workers=2\n"
    "  --json             one JSON object\n";

int Fail(const std::string& message, int code = 1) {
  std::fprintf(stderr, "mend bench: %s\n", message.c_str());
  return code;
}

// The recording with `markers` markers (a prefix, or shifted copies).
streaming::Motion WithMarkers(const streaming::Motion& in, int markers) {
  streaming::Motion out;
  out.rate_hz = in.rate_hz;
  out.Resize(in.frame_count(), markers);
  const int m0 = in.marker_count();
  for (int m = 0; m < markers; ++m) {
    const int src = m % m0, copy = m / m0;
    out.labels[size_t(m)] = copy == 0 ? in.labels[size_t(src)]
                                      : in.labels[size_t(src)] + "_" + std::to_string(copy);
    out.position_mm.middleCols(3 * m, 3) = in.position_mm.middleCols(3 * src, 3);
    out.position_mm.col(3 * m).array() += 2000.0 * copy;
    out.observed.col(m) = in.observed.col(src);
  }
  return out;
}

struct Sample {
  int64_t added_ns, end_to_end_ns, decode_ns, fill_ns, encode_ns;
  int64_t release_ns;  // -1: released by the end of the stream
};

int RunBench(const Args& args) {
  if (args.Has("help")) {
    std::fputs(kUsage, stdout);
    std::fputs(kCurveFlagsUsage, stdout);
    return 0;
  }
  const auto unknown = args.Unknown({"daemon-binary", "via", "subscribe", "control", "rate",
                                     "markers", "frames", "lookahead-ms", "warmup", "occlude", "seed",
                                     "daemon-options", "json", "curve-server-key", "curve-key"});
  if (!unknown.empty()) return Fail("unknown flag " + unknown[0] + "\n\n" + kUsage, 2);
  if (args.positional().size() != 1) return Fail(std::string("expected one FILE\n\n") + kUsage, 2);
  const bool own_daemon = args.Has("daemon-binary");
  if (own_daemon == args.Has("via"))
    return Fail("give exactly one of --daemon-binary PATH and --via INGEST", 2);
  if (args.Has("via") && !args.Has("subscribe"))
    return Fail("--via needs --subscribe PUBLISH_ENDPOINT", 2);
  std::string error;
  const double lookahead_ms = args.GetDouble("lookahead-ms", 0.0, &error);
  const long long warmup = args.GetInt("warmup", 0, &error);
  if (!error.empty()) return Fail(error, 2);

  auto loaded = LoadRecording(args.positional()[0], false);
  if (!loaded.ok()) return Fail(loaded.status().message());
  const double rate_hz = args.GetDouble("rate", loaded->rate_hz, &error);
  const long long markers = args.GetInt("markers", loaded->marker_count(), &error);
  const long long frames = args.GetInt("frames", loaded->frame_count(), &error);
  if (!error.empty()) return Fail(error, 2);
  if (!(rate_hz >= 0)) return Fail("--rate must be >= 0", 2);
  if (markers < 1 || markers > 4096) return Fail("--markers must be in [1, 4096]", 2);
  if (frames < 1) return Fail("--frames must be >= 1", 2);
  if (warmup < 0 || warmup >= frames) return Fail("--warmup must be in [0, frames)", 2);
  std::string occlusion_note;
  if (auto protocol_name = args.Get("occlude")) {
    const long long seed = args.GetInt("seed", 1, &error);
    if (!error.empty()) return Fail(error, 2);
    bool bad_name = false;
    auto note = CutNamedOcclusions(*protocol_name, seed, &*loaded, &bad_name);
    if (!note.ok()) return Fail(note.status().message(), bad_name ? 2 : 1);
    occlusion_note = *note;
  } else if (args.Has("seed")) {
    return Fail("--seed needs --occlude PROTOCOL", 2);
  }
  const streaming::Motion motion = WithMarkers(*loaded, static_cast<int>(markers));
  const double described_rate = rate_hz > 0 ? rate_hz : motion.rate_hz;

  // The daemon.
  std::optional<ChildProcess> daemon;
  std::string ingest, publish, control_endpoint;
  const std::string ready_file =
      "/tmp/mend-bench-" + std::to_string(getpid()) + "-" + std::to_string(RealtimeNowNs()) + ".ready";
  if (own_daemon) {
    std::vector<std::string> argv = {*args.Get("daemon-binary"), "--ingest", "tcp://127.0.0.1:*",
                                     "--publish", "tcp://127.0.0.1:*", "--control",
                                     "tcp://127.0.0.1:*", "--lookahead-ms",
                                     std::to_string(lookahead_ms), "--log-level", "warn",
                                     "--ready-file", ready_file};
    std::stringstream options(args.GetOr("daemon-options", ""));
    std::string option;
    while (std::getline(options, option, ',')) {
      if (option.empty()) continue;
      const auto eq = option.find('=');
      if (eq == std::string::npos || eq == 0)
        return Fail("--daemon-options: expected NAME=VALUE, got '" + option + "'", 2);
      argv.push_back("--" + option.substr(0, eq));
      argv.push_back(option.substr(eq + 1));
    }
    auto child = ChildProcess::Spawn(argv);
    if (!child.ok()) return Fail(child.status().message());
    daemon.emplace(std::move(*child));
    auto ready = WaitForReadyFile(ready_file, 10s, &*daemon);
    std::remove(ready_file.c_str());
    if (!ready.ok()) return Fail(ready.status().message() + " (see its messages above)");
    ingest = (*ready)["ingest"];
    publish = (*ready)["publish"];
    control_endpoint = (*ready)["control"];
  } else {
    ingest = *args.Get("via");
    publish = *args.Get("subscribe");
    control_endpoint = args.GetOr("control", "");
  }

  streaming::StreamInfo info;
  info.stream_id = "bench-" + std::to_string(getpid());
  info.labels = motion.labels;
  info.rate_hz = described_rate;
  info.source = "mend bench " + args.positional()[0];

  auto curve = CurveKeysFromArgs(args);
  if (!curve.ok()) return Fail(curve.status().ToString(), 2);
  RoundTripOptions trip_options;
  trip_options.ingest = ingest;
  trip_options.publish = publish;
  trip_options.curve = *curve;
  trip_options.pace_hz = rate_hz;
  // As fast as mendd takes them, but never more than half mendd's default
  // --publish-hwm ahead of what came back: past the HWM ZeroMQ's PUB drops
  // the subscriber's frames, and at 120,000+ frames/s this process's
  // subscriber fell that far behind in 2 of about 100 runs (1,996 and 6,737
  // of 40,500 frames lost). Throughput is then what the whole round trip
  // sustains without loss.
  if (rate_hz == 0) trip_options.max_in_flight = 5000;
  auto trip = RoundTrip::Open(info, trip_options);
  if (!trip.ok()) return Fail(trip.status().ToString());

  std::vector<Sample> samples;
  samples.reserve(static_cast<size_t>(frames));
  int64_t last_receive_ns = 0;
  (*trip)->StartSending(frames, [&motion](int64_t i) {
    return motion.FrameAt(static_cast<int>(i % motion.frame_count()));
  });
  const Status sent = (*trip)->ReceiveUntilEnd([&](const client::PublishEvent& event) {
    const auto* f = event.frame();
    if (!f) return;
    last_receive_ns = event.receive_time_ns;
    if (f->frame.input.sequence < static_cast<uint64_t>(warmup)) return;
    samples.push_back(Sample{f->timing.publish_time_ns - f->timing.receive_time_ns,
                             event.receive_time_ns - f->send_time_ns, f->timing.decode_ns,
                             f->timing.fill_ns, f->timing.encode_ns,
                             f->timing.release_receive_time_ns > 0
                                 ? f->timing.publish_time_ns - f->timing.release_receive_time_ns
                                 : -1});
  });
  if (!sent.ok()) return Fail(sent.message());
  const uint64_t received = static_cast<uint64_t>((*trip)->frames_received());
  const bool ended = (*trip)->ended();

  // mendd's own view.
  std::string daemon_json;
  std::string daemon_text;
  if (!control_endpoint.empty()) {
    client::ControlClientOptions control_options;
    control_options.curve = *curve;
    auto control = client::ControlClient::Connect(control_endpoint, control_options);
    if (control.ok()) {
      auto status = control->Status(info.stream_id);
      if (status.ok() && status->streams_size() == 1) {
        const auto& s = status->streams(0);
        const auto& l = s.added_latency();
        uint64_t rejects = 0;
        for (const auto& r : s.rejects()) rejects += r.count();
        daemon_json = ",\"mendd_status\":{\"frames_in\":" + std::to_string(s.frames_in()) +
                      ",\"frames_out\":" + std::to_string(s.frames_out()) +
                      ",\"rejects\":" + std::to_string(rejects) +
                      ",\"deadline_missed\":" + std::to_string(s.deadline_missed()) +
                      ",\"added_latency_p50_us\":" + JsonNumber(l.p50_ns() / 1e3) +
                      ",\"added_latency_p99_us\":" + JsonNumber(l.p99_ns() / 1e3) +
                      ",\"added_latency_p999_us\":" + JsonNumber(l.p999_ns() / 1e3) +
                      ",\"added_latency_max_us\":" + JsonNumber(l.max_ns() / 1e3) + "}";
        char buffer[256];
        std::snprintf(buffer, sizeof(buffer),
                      "mendd status: %llu in, %llu out, %llu rejects, %llu deadline missed; its own "
                      "histogram: p50 %.1f us, p99 %.1f us, p99.9 %.1f us",
                      static_cast<unsigned long long>(s.frames_in()),
                      static_cast<unsigned long long>(s.frames_out()),
                      static_cast<unsigned long long>(rejects),
                      static_cast<unsigned long long>(s.deadline_missed()), l.p50_ns() / 1e3,
                      l.p99_ns() / 1e3, l.p999_ns() / 1e3);
        daemon_text = buffer;
      }
    }
  }
  int daemon_exit = 0;
  if (daemon) {
    auto code = daemon->Stop(SIGTERM, 10s);
    daemon_exit = code.ok() ? *code : -1;
  }

  std::vector<int64_t> added, release, e2e, decode, fill, encode;
  for (const Sample& s : samples) {
    added.push_back(s.added_ns);
    if (s.release_ns >= 0) release.push_back(s.release_ns);
    e2e.push_back(s.end_to_end_ns);
    decode.push_back(s.decode_ns);
    fill.push_back(s.fill_ns);
    encode.push_back(s.encode_ns);
  }
  const auto added_s = Summarize(added), release_s = Summarize(release), e2e_s = Summarize(e2e), decode_s = Summarize(decode),
             fill_s = Summarize(fill), encode_s = Summarize(encode);
  const double span_s = double(last_receive_ns - (*trip)->first_send_ns()) / 1e9;
  const double throughput = span_s > 0 ? double(received) / span_s : 0.0;
  const Machine machine = DescribeMachine();
  const int lookahead_frames = streaming::FramesForMilliseconds(lookahead_ms, described_rate);

  if (args.Has("json")) {
    std::string j = "{\"machine\":" + machine.Json() + ",\"file\":" + JsonString(args.positional()[0]) +
                    ",\"markers\":" + std::to_string(markers) + ",\"rate_hz\":" + JsonNumber(rate_hz) +
                    ",\"lookahead_ms\":" + JsonNumber(lookahead_ms) +
                    ",\"lookahead_frames\":" + std::to_string(lookahead_frames) +
                    ",\"occlusions\":" + JsonString(args.GetOr("occlude", "")) +
                    ",\"frames_sent\":" + std::to_string(frames) +
                    ",\"frames_received\":" + std::to_string(received) +
                    ",\"frames_published\":" + std::to_string((*trip)->frames_published()) +
                    ",\"frames_measured\":" + std::to_string(samples.size()) +
                    ",\"ended\":" + (ended ? "true" : "false") +
                    ",\"throughput_fps\":" + JsonNumber(throughput) +
                    ",\"mendd_added_latency\":" + added_s.Json() +
                    ",\"mendd_release_latency\":" + release_s.Json() +
                    ",\"producer_to_subscriber_latency\":" + e2e_s.Json() +
                    ",\"stages\":{\"decode\":" + decode_s.Json() + ",\"fill\":" + fill_s.Json() +
                    ",\"encode\":" + encode_s.Json() + "}" + daemon_json +
                    ",\"daemon_exit_code\":" + std::to_string(daemon_exit) + "}\n";
    std::fputs(j.c_str(), stdout);
  } else {
    std::printf("machine: %s, %d cores\n", machine.cpu_model.c_str(), machine.cores);
    std::printf("stream: %s, %lld markers, %lld frames at %s, lookahead %g ms (%d frames)%s\n",
                args.positional()[0].c_str(), markers, frames,
                rate_hz > 0 ? (JsonNumber(rate_hz) + " Hz").c_str() : "full speed", lookahead_ms,
                lookahead_frames, occlusion_note.c_str());
    std::printf("received %llu of %lld frames%s; throughput %.0f frames/s\n",
                static_cast<unsigned long long>(received), frames, ended ? "" : " (no end of stream)",
                throughput);
    const int64_t published = (*trip)->frames_published();
    if (published > static_cast<int64_t>(received))
      std::printf("  %lld frames mendd published never arrived: ZeroMQ's PUB drops a subscriber's "
                  "messages while it is --publish-hwm behind (docs/daemon.md, slow subscribers)\n",
                  static_cast<long long>(published - static_cast<int64_t>(received)));
    PrintAddedLatency(added_s, release_s, samples.size());
    std::printf("latency producer -> subscriber:             %s\n", e2e_s.Text().c_str());
    std::printf("stage decode: %s\n", decode_s.Text().c_str());
    std::printf("stage fill:   %s\n", fill_s.Text().c_str());
    std::printf("stage encode: %s\n", encode_s.Text().c_str());
    if (!daemon_text.empty()) std::printf("%s\n", daemon_text.c_str());
  }
  return received == static_cast<uint64_t>(frames) ? 0 : 1;
}

}  // namespace
}  // namespace mend::tool

MEND_COMMAND(bench, "end-to-end latency through a real mendd on loopback", mend::tool::RunBench,
             "json");
