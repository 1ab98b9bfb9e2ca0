#!/usr/bin/python3
"""Subscribe to mendd's repaired frames, written against the .proto file alone.

The cross-language check of the wire schema: this script knows nothing of the
C++ code. It compiles proto/mend/v1/mend.proto with protoc into a temporary
directory at run time, subscribes to a mendd publish endpoint with pyzmq and
prints one JSON object per line:

  {"event":"ready", ...}         once subscribed (with --ready)
  {"event":"description", ...}   a stream (re)started
  {"event":"frame", ...}         a repaired frame: marker state counts, the
                                 FNV-1a 64 hash of its float32 positions (little
                                 endian, as on the wire), the first marker's
                                 position, timings
  {"event":"ended", ...}         a stream ended
  {"event":"error", ...}         a message that does not decode (skipped)
  {"event":"summary", ...}       last line: counts per stream

--summary prints only the last line. Stops after --count frames, after
--idle-timeout seconds without a message, after the first StreamEnded with
--until-ended, or on SIGINT/SIGTERM. Exit status 0, or 1 if protoc or the
socket fails, 2 for bad usage.

Needs python3-zmq and python3-protobuf (Debian) and protoc; run it with the
system interpreter: /usr/bin/python3 tools/python/mend_subscriber.py
--endpoint tcp://127.0.0.1:5551 [--stream 85_02].
"""

import argparse
import importlib.util
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time

FNV_OFFSET = 0xCBF29CE484222325
FNV_PRIME = 0x100000001B3


def fnv1a64(data):
    h = FNV_OFFSET
    for b in data:
        h ^= b
        h = (h * FNV_PRIME) & 0xFFFFFFFFFFFFFFFF
    return "%016x" % h


def default_proto_path():
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [
        os.path.join(here, "..", "..", "proto", "mend", "v1", "mend.proto"),         # source tree
        os.path.join(here, "..", "proto", "mend", "v1", "mend.proto"),  # installed: share/mend/python
    ]
    for c in candidates:
        if os.path.isfile(c):
            return os.path.normpath(c)
    return os.path.normpath(candidates[0])


def find_protoc(requested):
    if requested:
        return requested
    found = shutil.which("protoc")
    if found:
        return found
    if os.access("/usr/bin/protoc", os.X_OK):
        return "/usr/bin/protoc"
    return None


def load_schema(proto_path, protoc, workdir):
    """Compiles mend.proto with protoc --python_out and imports the result."""
    proto_path = os.path.abspath(proto_path)
    # The import path root is three levels above mend/v1/mend.proto.
    rel = os.path.join("mend", "v1", "mend.proto")
    if not proto_path.endswith(rel):
        raise RuntimeError("expected a path ending in %s, got %s" % (rel, proto_path))
    root = proto_path[: -len(rel)]
    result = subprocess.run(
        [protoc, "--python_out=" + workdir, "-I", root, proto_path],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if result.returncode != 0:
        raise RuntimeError("protoc failed (%d): %s" % (result.returncode, result.stderr.strip()))
    module_path = os.path.join(workdir, "mend", "v1", "mend_pb2.py")
    spec = importlib.util.spec_from_file_location("mend_v1_mend_pb2", module_path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def emit(obj):
    sys.stdout.write(json.dumps(obj, sort_keys=True, separators=(",", ":")) + "\n")
    sys.stdout.flush()


def frame_summary(pb, frame, receive_time_ns):
    counts = {"observed": 0, "filled": 0, "predicted": 0, "unrecoverable": 0}
    names = {
        pb.MARKER_STATE_OBSERVED: "observed",
        pb.MARKER_STATE_FILLED: "filled",
        pb.MARKER_STATE_PREDICTED: "predicted",
        pb.MARKER_STATE_UNRECOVERABLE: "unrecoverable",
    }
    for s in frame.state:
        counts[names.get(s, "unrecoverable")] += 1
    positions = list(frame.position_mm)
    packed = struct.pack("<%df" % len(positions), *positions)
    out = {
        "event": "frame",
        "stream_id": frame.stream_id,
        "epoch": frame.epoch,
        "sequence": frame.sequence,
        "capture_time_ns": frame.capture_time_ns,
        "markers": len(frame.state),
        "position_fnv1a": fnv1a64(packed),
        "first_position_mm": positions[:3],
        "deadline_missed": frame.deadline_missed,
        "held_frames": frame.timing.held_frames,
        "added_latency_ns": frame.timing.publish_time_ns - frame.timing.receive_time_ns,
    }
    if frame.timing.release_receive_time_ns:
        out["release_latency_ns"] = frame.timing.publish_time_ns - frame.timing.release_receive_time_ns
    if frame.send_time_ns:
        out["end_to_end_ns"] = receive_time_ns - frame.send_time_ns
    out.update(counts)
    return out


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--endpoint", required=True, help="mendd publish endpoint, e.g. tcp://127.0.0.1:5551")
    parser.add_argument("--stream", default="", help="stream id to receive (default: every stream)")
    parser.add_argument("--proto", default=default_proto_path(), help="path to mend/v1/mend.proto")
    parser.add_argument("--protoc", default=None, help="protoc binary (default: from PATH)")
    parser.add_argument("--count", type=int, default=0, help="stop after this many frames (0 = no limit)")
    parser.add_argument("--idle-timeout", type=float, default=0.0,
                        help="stop after this many seconds without a message (0 = never)")
    parser.add_argument("--until-ended", action="store_true", help="stop after the first StreamEnded")
    parser.add_argument("--summary", action="store_true", help="print only the final summary line")
    parser.add_argument("--ready", action="store_true", help="print a ready line once subscribed")
    args = parser.parse_args(argv)
    if args.count < 0 or args.idle_timeout < 0:
        parser.error("--count and --idle-timeout must be >= 0")

    import zmq  # after argument parsing, so --help works without pyzmq

    protoc = find_protoc(args.protoc)
    if protoc is None:
        sys.stderr.write("mend_subscriber: protoc not found (install protobuf-compiler)\n")
        return 1

    stop = {"now": False}

    def on_signal(signum, _frame):
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    with tempfile.TemporaryDirectory(prefix="mend_pb_") as workdir:
        try:
            pb = load_schema(args.proto, protoc, workdir)
        except (RuntimeError, OSError) as e:
            sys.stderr.write("mend_subscriber: cannot compile %s: %s\n" % (args.proto, e))
            return 1

        context = zmq.Context()
        socket = context.socket(zmq.SUB)
        socket.setsockopt(zmq.LINGER, 0)
        try:
            socket.connect(args.endpoint)
        except zmq.ZMQError as e:
            sys.stderr.write("mend_subscriber: connect %s: %s\n" % (args.endpoint, e))
            return 1
        socket.setsockopt(zmq.SUBSCRIBE, args.stream.encode())
        if args.ready:
            emit({"event": "ready", "endpoint": args.endpoint, "stream": args.stream})

        poller = zmq.Poller()
        poller.register(socket, zmq.POLLIN)
        streams = {}
        totals = {"frames": 0, "descriptions": 0, "ended": 0, "errors": 0, "filtered": 0}
        last_message = time.monotonic()

        def stream(stream_id):
            return streams.setdefault(stream_id, {"frames": 0, "first_sequence": None,
                                                  "last_sequence": None, "observed": 0,
                                                  "filled": 0, "predicted": 0,
                                                  "unrecoverable": 0})

        while not stop["now"]:
            if args.count and totals["frames"] >= args.count:
                break
            wait_ms = 200
            if args.idle_timeout:
                left = args.idle_timeout - (time.monotonic() - last_message)
                if left <= 0:
                    break
                wait_ms = max(1, min(wait_ms, int(left * 1000) + 1))
            try:
                ready = dict(poller.poll(wait_ms))
            except zmq.ZMQError as e:
                if e.errno == getattr(zmq, "EINTR", 4):
                    continue
                raise
            if socket not in ready:
                continue
            parts = socket.recv_multipart()
            receive_time_ns = time.time_ns()
            last_message = time.monotonic()
            if len(parts) != 2:
                totals["errors"] += 1
                if not args.summary:
                    emit({"event": "error", "error": "message with %d parts" % len(parts)})
                continue
            topic = parts[0].decode("utf-8", "replace")
            if args.stream and topic != args.stream:
                totals["filtered"] += 1  # prefix match of another stream id
                continue
            message = pb.PublishMessage()
            try:
                message.ParseFromString(parts[1])
            except Exception as e:  # the protobuf runtime raises DecodeError
                totals["errors"] += 1
                if not args.summary:
                    emit({"event": "error", "topic": topic, "error": str(e)})
                continue
            body = message.WhichOneof("body")
            if body == "frame":
                f = message.frame
                summary = frame_summary(pb, f, receive_time_ns)
                s = stream(f.stream_id)
                s["frames"] += 1
                if s["first_sequence"] is None:
                    s["first_sequence"] = f.sequence
                s["last_sequence"] = f.sequence
                for k in ("observed", "filled", "predicted", "unrecoverable"):
                    s[k] += summary[k]
                totals["frames"] += 1
                if not args.summary:
                    emit(summary)
            elif body == "description":
                d = message.description
                totals["descriptions"] += 1
                stream(d.stream_id)
                if not args.summary:
                    emit({"event": "description", "stream_id": d.stream_id, "epoch": d.epoch,
                          "markers": len(d.labels), "rate_hz": d.rate_hz,
                          "labels": list(d.labels)[:3], "source": d.source})
            elif body == "ended":
                e = message.ended
                totals["ended"] += 1
                stream(e.stream_id)
                if not args.summary:
                    emit({"event": "ended", "stream_id": e.stream_id, "epoch": e.epoch,
                          "frames_published": e.frames_published, "reason": e.reason})
                if args.until_ended:
                    break
            else:
                totals["errors"] += 1
                if not args.summary:
                    emit({"event": "error", "topic": topic, "error": "message without a body"})

        socket.close()
        context.term()
        out = {"event": "summary", "streams": streams}
        out.update(totals)
        emit(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
