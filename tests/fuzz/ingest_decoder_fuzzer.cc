// libFuzzer target: proto/codec.h IngestDecoder on arbitrary bytes, i.e.
// whatever a producer (or anyone) can PUSH to mendd's ingest socket.
//
// Invariants beyond "no crash, no out-of-bounds read":
//   - a failure is a non-OK Status with a message and one of
//     reject::kIngestCauses;
//   - one long-lived decoder (its arena and output reused across inputs, as in
//     mendd) and the free function DecodeIngest agree on every input: same
//     outcome, same cause, same values;
//   - a description passes ValidateStreamInfo with the decoder's limits;
//   - a frame has 3 x markers positions, 0 or markers residuals, 0/1 mask
//     entries, finite values, 0 under missing markers, and fits
//     CheckFrameAgainst a stream of that many markers;
//   - re-encoding the decoded message (IngestEncoder) and decoding the result
//     gives the same values bit for bit (the float32-exact contract), with no
//     invalid values left, and encoding that again gives the same bytes.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <variant>

#include <google/protobuf/stubs/logging.h>

#include "fuzz_check.h"
#include "proto/codec.h"

namespace {

namespace proto = mend::proto;
using mend::fuzz::SameBits;

bool KnownCause(std::string_view cause) {
  for (std::string_view c : proto::reject::kIngestCauses) {
    if (c == cause) return true;
  }
  return false;
}

void CheckSameDescription(const proto::Description& a, const proto::Description& b,
                          const std::string& what) {
  MEND_FUZZ_CHECK(a.info.stream_id == b.info.stream_id && a.info.source == b.info.source &&
                      a.info.labels == b.info.labels && SameBits(a.info.rate_hz, b.info.rate_hz) &&
                      a.epoch == b.epoch && a.units == b.units,
                  what + ": descriptions differ");
  MEND_FUZZ_CHECK(a.info.skeleton.size() == b.info.skeleton.size(), what + ": bone counts");
  for (size_t i = 0; i < a.info.skeleton.size(); ++i) {
    const mend::streaming::Bone &x = a.info.skeleton[i], &y = b.info.skeleton[i];
    MEND_FUZZ_CHECK(x.a == y.a && x.b == y.b && SameBits(x.length_mm, y.length_mm),
                    what + ": bone " + std::to_string(i));
  }
}

void CheckSameFrame(const proto::IngestFrame& a, const proto::IngestFrame& b,
                    const std::string& what) {
  MEND_FUZZ_CHECK(a.stream_id == b.stream_id && a.epoch == b.epoch &&
                      a.send_time_ns == b.send_time_ns && a.frame.sequence == b.frame.sequence &&
                      a.frame.capture_time_ns == b.frame.capture_time_ns,
                  what + ": frame header differs");
  MEND_FUZZ_CHECK(a.frame.observed == b.frame.observed, what + ": masks differ");
  MEND_FUZZ_CHECK(a.frame.position_mm.size() == b.frame.position_mm.size() &&
                      a.frame.residual_mm.size() == b.frame.residual_mm.size(),
                  what + ": sizes differ");
  for (long i = 0; i < a.frame.position_mm.size(); ++i) {
    MEND_FUZZ_CHECK(SameBits(a.frame.position_mm[i], b.frame.position_mm[i]),
                    what + ": position " + std::to_string(i));
  }
  for (long i = 0; i < a.frame.residual_mm.size(); ++i) {
    MEND_FUZZ_CHECK(SameBits(a.frame.residual_mm[i], b.frame.residual_mm[i]),
                    what + ": residual " + std::to_string(i));
  }
}

void CheckSame(const proto::Ingest& a, const proto::Ingest& b, const std::string& what) {
  MEND_FUZZ_CHECK(a.index() == b.index(), what + ": different message kinds");
  if (const auto* d = std::get_if<proto::Description>(&a)) {
    CheckSameDescription(*d, std::get<proto::Description>(b), what);
  } else if (const auto* f = std::get_if<proto::IngestFrame>(&a)) {
    const auto& g = std::get<proto::IngestFrame>(b);
    CheckSameFrame(*f, g, what);
    MEND_FUZZ_CHECK(f->invalid_values == g.invalid_values &&
                        f->invalid_residuals == g.invalid_residuals,
                    what + ": invalid counts differ");
  } else {
    const auto& e = std::get<proto::EndOfStream>(a);
    const auto& x = std::get<proto::EndOfStream>(b);
    MEND_FUZZ_CHECK(e.stream_id == x.stream_id && e.epoch == x.epoch &&
                        e.last_sequence == x.last_sequence,
                    what + ": ends differ");
  }
}

void CheckFrame(const proto::IngestFrame& in) {
  const mend::streaming::Frame& f = in.frame;
  const int n = f.marker_count();
  MEND_FUZZ_CHECK(n >= 1, "frame without markers");
  MEND_FUZZ_CHECK(f.position_mm.size() == 3 * n,
                  std::to_string(f.position_mm.size()) + " positions for " + std::to_string(n) +
                      " markers");
  MEND_FUZZ_CHECK(f.residual_mm.size() == 0 || f.residual_mm.size() == n,
                  std::to_string(f.residual_mm.size()) + " residuals for " + std::to_string(n) +
                      " markers");
  MEND_FUZZ_CHECK(in.invalid_values >= 0 && in.invalid_values <= n &&
                      in.invalid_residuals >= 0 && in.invalid_residuals <= f.residual_mm.size(),
                  "invalid counts out of range");
  for (int i = 0; i < n; ++i) {
    MEND_FUZZ_CHECK(f.observed[size_t(i)] <= 1, "mask entry not 0/1");
    for (int c = 0; c < 3; ++c) {
      const double v = f.position_mm[3 * i + c];
      MEND_FUZZ_CHECK(std::isfinite(v), "non-finite position");
      MEND_FUZZ_CHECK(f.observed[size_t(i)] || v == 0.0, "missing marker not 0");
      MEND_FUZZ_CHECK(SameBits(static_cast<double>(static_cast<float>(v)), v),
                      "position not float32-exact");
    }
  }
  for (long i = 0; i < f.residual_mm.size(); ++i) {
    MEND_FUZZ_CHECK(std::isfinite(f.residual_mm[i]), "non-finite residual");
  }
  mend::streaming::StreamInfo info;
  info.stream_id = in.stream_id;
  info.labels.resize(size_t(n));
  std::string_view cause;
  mend::Status against = proto::CheckFrameAgainst(info, f, &cause);
  MEND_FUZZ_CHECK(against.ok(), "CheckFrameAgainst a stream of its own size: " + against.message());
}

// Encodes `in` again; empty on failure (which is itself an invariant failure).
std::string Reencode(proto::IngestEncoder& encoder, const proto::Ingest& in) {
  std::string out;
  mend::Status s;
  if (const auto* d = std::get_if<proto::Description>(&in)) {
    s = encoder.EncodeDescription(d->info, d->epoch, &out, d->units);
  } else if (const auto* f = std::get_if<proto::IngestFrame>(&in)) {
    s = encoder.EncodeFrame(f->stream_id, f->epoch, f->frame, f->send_time_ns, &out);
  } else {
    const auto& e = std::get<proto::EndOfStream>(in);
    s = encoder.EncodeEnd(e.stream_id, e.epoch, e.last_sequence, &out);
  }
  MEND_FUZZ_CHECK(s.ok(), "re-encoding a decoded message fails: " + s.message());
  return out;
}

}  // namespace

// protobuf logs an ERROR line for every string field that is not UTF-8; the
// decoder reports those inputs as "malformed" already, and the log would
// drown libFuzzer's output and slow it down.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // As in mendd: one decoder and one output object for every message.
  static proto::IngestDecoder* decoder = new proto::IngestDecoder();
  static proto::Ingest* out = new proto::Ingest();
  static proto::IngestEncoder* encoder = new proto::IngestEncoder();

  std::string_view cause;
  const mend::Status s = decoder->DecodeInto(data, size, out, &cause);
  std::string_view fresh_cause;
  mend::Result<proto::Ingest> fresh = proto::DecodeIngest(data, size, {}, &fresh_cause);
  MEND_FUZZ_CHECK(s.ok() == fresh.ok(), "reused and fresh decoders disagree: " + s.message() +
                                            " / " + fresh.status().message());
  if (!s.ok()) {
    MEND_FUZZ_CHECK(!s.message().empty(), "rejection without a message");
    MEND_FUZZ_CHECK(KnownCause(cause), "unknown reject cause '" + std::string(cause) + "'");
    MEND_FUZZ_CHECK(cause == fresh_cause && s.code() == fresh.status().code(),
                    "reused and fresh decoders reject differently");
    return 0;
  }
  CheckSame(*out, *fresh, "reused vs fresh decoder");

  if (const auto* d = std::get_if<proto::Description>(out)) {
    std::string_view why;
    mend::Status valid = proto::ValidateStreamInfo(d->info, decoder->limits(), &why);
    MEND_FUZZ_CHECK(valid.ok(), "accepted description fails validation: " + valid.message());
    MEND_FUZZ_CHECK(d->units.empty() || d->units == "mm", "units '" + d->units + "'");
  } else if (const auto* f = std::get_if<proto::IngestFrame>(out)) {
    CheckFrame(*f);
  } else {
    const auto& e = std::get<proto::EndOfStream>(*out);
    MEND_FUZZ_CHECK(!e.stream_id.empty() && e.stream_id.size() <= proto::kMaxStreamIdBytes,
                    "end of stream with a bad stream id");
  }

  const std::string bytes = Reencode(*encoder, *out);
  mend::Result<proto::Ingest> again = proto::DecodeIngest(bytes.data(), bytes.size());
  MEND_FUZZ_CHECK(again.ok(), "re-encoded message does not decode: " + again.status().message());
  if (const auto* f = std::get_if<proto::IngestFrame>(&*again)) {
    MEND_FUZZ_CHECK(f->invalid_values == 0 && f->invalid_residuals == 0,
                    "re-encoded frame has invalid values");
    CheckSameFrame(std::get<proto::IngestFrame>(*out), *f, "decode/encode/decode");
  } else {
    CheckSame(*out, *again, "decode/encode/decode");
  }
  MEND_FUZZ_CHECK(Reencode(*encoder, *again) == bytes, "encoder is not canonical");
  return 0;
}
