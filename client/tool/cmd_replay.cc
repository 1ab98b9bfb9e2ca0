// `mend replay FILE --to ENDPOINT`: plays a recording into mendd as a live
// stream: description, frames (paced by their capture times, or as fast as
// mendd takes them), end of stream.
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>

#include "client/producer.h"
#include "client/tool/command.h"
#include "client/tool/tool_util.h"

namespace mend::tool {
namespace {

const char* kUsage =
    "usage: mend replay FILE --to ENDPOINT [--stream ID] [--speed X] [--loop N]\n"
    "                   [--occlude PROTOCOL --seed N] [--epoch N] [--describe-every-ms N]\n"
    "                   [--keep-unlabelled] [--quiet]\n"
    "\n"
    "Plays a .c3d/.trc/.csv recording into mendd's ingest endpoint as a live stream:\n"
    "its description, every frame, then an end of stream.\n"
    "\n"
    "  --to ENDPOINT          mendd's ingest endpoint, e.g. tcp://127.0.0.1:7001\n"
    "  --stream ID            stream id (default: the file name without extension)\n"
    "  --speed X              X times real time (default 1); 0 = as fast as mendd takes it\n"
    "  --loop N               play the recording N times in one stream (default 1)\n"
    "  --occlude PROTOCOL     cut simulated occlusions first: short, long, burst, edge, flicker\n"
    "  --seed N               seed of the occlusions (default 1)\n"
    "  --epoch N              producer epoch (default: the start time in ns, new per run)\n"
    "  --describe-every-ms N  repeat the description this often, so a restarted mendd\n"
    "                         picks the stream up again (default 1000; 0 = once)\n"
    "  --keep-unlabelled      keep unlabelled '*N' channels (dropped by default)\n"
    "  --quiet                print nothing on success\n";

int Fail(const std::string& message, int code = 1) {
  std::fprintf(stderr, "mend replay: %s\n", message.c_str());
  return code;
}

int RunReplay(const Args& args) {
  if (args.Has("help")) {
    std::fputs(kUsage, stdout);
    std::fputs(kCurveFlagsUsage, stdout);
    return 0;
  }
  const auto unknown = args.Unknown({"to", "stream", "speed", "loop", "occlude", "seed", "epoch",
                                     "describe-every-ms", "keep-unlabelled", "quiet",
                                     "curve-server-key", "curve-key"});
  if (!unknown.empty()) return Fail("unknown flag " + unknown[0] + "\n\n" + kUsage, 2);
  if (args.positional().size() != 1) return Fail(std::string("expected one FILE\n\n") + kUsage, 2);
  const auto to = args.Get("to");
  if (!to || to->empty()) return Fail("--to ENDPOINT is required", 2);
  std::string error;
  const double speed = args.GetDouble("speed", 1.0, &error);
  const long long loops = args.GetInt("loop", 1, &error);
  const long long seed = args.GetInt("seed", 1, &error);
  const long long describe_every_ms = args.GetInt("describe-every-ms", 1000, &error);
  const long long epoch_flag = args.GetInt("epoch", -1, &error);
  if (!error.empty()) return Fail(error, 2);
  if (!(speed >= 0)) return Fail("--speed must be >= 0", 2);
  if (loops < 1) return Fail("--loop must be >= 1", 2);
  if (describe_every_ms < 0) return Fail("--describe-every-ms must be >= 0", 2);
  const bool quiet = args.Has("quiet");

  const std::string path = args.positional()[0];
  auto loaded = LoadRecording(path, args.Has("keep-unlabelled"));
  if (!loaded.ok()) return Fail(loaded.status().message());
  streaming::Motion motion = std::move(*loaded);
  std::string occlusion_note;
  if (auto protocol_name = args.Get("occlude")) {
    bool bad_name = false;
    auto note = CutNamedOcclusions(*protocol_name, seed, &motion, &bad_name);
    if (!note.ok()) return Fail(note.status().message(), bad_name ? 2 : 1);
    occlusion_note = *note;
  }

  streaming::StreamInfo info;
  info.stream_id = args.GetOr("stream", StreamIdForPath(path));
  info.labels = motion.labels;
  info.rate_hz = motion.rate_hz;
  info.skeleton = motion.skeleton;
  info.source = "mend replay " + path;
  const uint64_t epoch =
      epoch_flag >= 0 ? static_cast<uint64_t>(epoch_flag) : static_cast<uint64_t>(RealtimeNowNs());

  client::ProducerOptions producer_options;
  // At full speed the last frames may still be queued when we are done: give
  // mendd time to take them (a dead daemon costs at most this at exit).
  producer_options.linger_ms = 10000;
  auto curve = CurveKeysFromArgs(args);
  if (!curve.ok()) return Fail(curve.status().ToString(), 2);
  producer_options.curve = *curve;
  auto producer = client::Producer::Connect(*to, producer_options);
  if (!producer.ok()) return Fail(producer.status().ToString());

  auto send = [&](auto&& fn, const char* what) -> bool {
    bool warned = false;
    for (;;) {
      auto r = fn();
      if (!r.ok()) {
        Fail(std::string("cannot send ") + what + ": " + r.status().ToString());
        return false;
      }
      if (r->has_value()) return true;
      if (!warned && !quiet)
        std::fprintf(stderr, "mend replay: mendd is not taking messages; waiting\n");
      warned = true;
    }
  };

  if (!send([&] { return producer->SendDescription(info, epoch); }, "the description")) return 1;
  const int frames = motion.frame_count();
  const auto start = std::chrono::steady_clock::now();
  auto last_description = start;
  const double period_s = 1.0 / motion.rate_hz;
  uint64_t sequence = 0;
  for (long long loop = 0; loop < loops; ++loop) {
    for (int f = 0; f < frames; ++f, ++sequence) {
      if (speed > 0) {
        const auto due = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                     std::chrono::duration<double>(double(sequence) * period_s / speed));
        std::this_thread::sleep_until(due);
      }
      const auto now = std::chrono::steady_clock::now();
      if (describe_every_ms > 0 && now - last_description >= std::chrono::milliseconds(describe_every_ms)) {
        if (!send([&] { return producer->SendDescription(info, epoch); }, "the description")) return 1;
        last_description = now;
      }
      streaming::Frame frame = motion.FrameAt(f);
      frame.sequence = sequence;
      frame.capture_time_ns = static_cast<int64_t>(double(sequence) * 1e9 / motion.rate_hz);
      if (!send([&] { return producer->SendFrame(info.stream_id, epoch, frame); }, "a frame")) return 1;
    }
  }
  const uint64_t last = sequence == 0 ? 0 : sequence - 1;
  if (!send([&] { return producer->SendEnd(info.stream_id, epoch, last); }, "the end of stream")) return 1;
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (!quiet) {
    std::printf("replayed %llu frames of %s as stream '%s' (epoch %llu, %d markers at %g Hz) to %s "
                "in %.3f s (%.0f frames/s)%s\n",
                static_cast<unsigned long long>(sequence), path.c_str(), info.stream_id.c_str(),
                static_cast<unsigned long long>(epoch), motion.marker_count(), motion.rate_hz,
                to->c_str(), seconds, seconds > 0 ? double(sequence) / seconds : 0.0,
                occlusion_note.c_str());
  }
  return 0;  // the producer lingers so queued messages leave
}

}  // namespace
}  // namespace mend::tool

MEND_COMMAND(replay, "play a recording into mendd as a live stream", mend::tool::RunReplay,
             "keep-unlabelled", "quiet");
