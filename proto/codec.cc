#include "proto/codec.h"

#include <climits>
#include <cmath>
#include <limits>
#include <string>
#include <unordered_set>
#include <utility>

#include <google/protobuf/arena.h>

namespace mend::proto {
namespace {

namespace pb = google::protobuf;

// Big enough for a description of a few hundred markers or a frame of a few
// thousand; anything larger spills into blocks the arena frees on Reset().
constexpr size_t kArenaInitialBlockBytes = 64 * 1024;

Status Fail(std::string_view* out_cause, std::string_view cause, StatusCode code,
            std::string message) {
  if (out_cause) *out_cause = cause;
  return Status(code, std::move(message));
}

std::string Quote(std::string_view s) {
  // Stream ids and labels come from outside: keep messages printable and short.
  std::string out = "'";
  size_t n = 0;
  for (char c : s) {
    if (++n > 80) {
      out += "...";
      break;
    }
    unsigned char u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f) {
      static const char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[u >> 4];
      out += kHex[u & 15];
    } else {
      out += c;
    }
  }
  out += "'";
  return out;
}

std::string FrameWhere(std::string_view stream_id, uint64_t epoch, uint64_t sequence) {
  return "frame of stream " + Quote(stream_id) + " (epoch " + std::to_string(epoch) +
         ", sequence " + std::to_string(sequence) + ")";
}

// double -> float32, rounding to nearest (IEEE: beyond the float range gives
// +-inf, which is implementation-defined rather than undefined with IEC 559).
inline float NarrowToFloat(double v) { return static_cast<float>(v); }

Status CheckUnits(std::string_view units, std::string_view stream_id,
                  std::string_view* reject_cause) {
  if (units.empty() || units == "mm") return Status::Ok();
  return Fail(reject_cause, reject::kBadUnits, StatusCode::kInvalidArgument,
              "stream description " + Quote(stream_id) + ": units " + Quote(units) +
                  " are not supported; send positions in millimetres with units \"mm\" (or empty)");
}

// `where` is a callable building the message prefix: only called on failure,
// so the success path allocates nothing.
template <typename Where>
Status CheckCount(int count, int markers, std::string_view field, std::string_view cause,
                  const Where& where, std::string_view* reject_cause) {
  if (count == 0 || count == markers) return Status::Ok();
  return Fail(reject_cause, cause, StatusCode::kInvalidArgument,
              where() + ": " + std::to_string(count) + " " + std::string(field) + " values for " +
                  std::to_string(markers) + " markers (send 0 or one per marker)");
}

Status Serialize(const pb::MessageLite& message, std::string* out) {
  if (!message.SerializeToString(out)) {
    return Status::Internal("could not serialize " + message.GetTypeName() + " (" +
                            std::to_string(message.ByteSizeLong()) + " bytes)");
  }
  return Status::Ok();
}

std::unique_ptr<pb::Arena> MakeArena(char* block) {
  pb::ArenaOptions options;
  options.initial_block = block;
  options.initial_block_size = kArenaInitialBlockBytes;
  return std::make_unique<pb::Arena>(options);
}

// Wire description -> Description, with every ingest rule.
Status FromWireDescription(const mend::v1::StreamDescription& d, const IngestLimits& limits,
                           Description* out, std::string_view* reject_cause) {
  if (Status s = ValidateStreamId(d.stream_id(), reject_cause); !s.ok()) {
    return Status(s.code(), "stream description: " + s.message());
  }
  const std::string where = "stream description " + Quote(d.stream_id());
  // Size limits on the wire form first, so a hostile message costs nothing.
  if (d.labels_size() > limits.max_markers) {
    return Fail(reject_cause, reject::kOversized, StatusCode::kOutOfRange,
                where + ": " + std::to_string(d.labels_size()) + " labels, more than the limit of " +
                    std::to_string(limits.max_markers) + " markers");
  }
  if (d.skeleton_size() > limits.max_bones) {
    return Fail(reject_cause, reject::kOversized, StatusCode::kOutOfRange,
                where + ": " + std::to_string(d.skeleton_size()) +
                    " bones, more than the limit of " + std::to_string(limits.max_bones));
  }
  if (Status s = CheckUnits(d.units(), d.stream_id(), reject_cause); !s.ok()) return s;
  for (const mend::v1::Bone& b : d.skeleton()) {
    if (b.marker_a() >= static_cast<uint32_t>(d.labels_size()) ||
        b.marker_b() >= static_cast<uint32_t>(d.labels_size())) {
      return Fail(reject_cause, reject::kBadSkeleton, StatusCode::kInvalidArgument,
                  where + ": bone (" + std::to_string(b.marker_a()) + ", " +
                      std::to_string(b.marker_b()) + ") refers past the " +
                      std::to_string(d.labels_size()) +
                      " labels (bone indices are 0-based indices into labels)");
    }
  }
  streaming::StreamInfo& info = out->info;
  info.stream_id = d.stream_id();
  info.source = d.source();
  info.labels.assign(d.labels().begin(), d.labels().end());
  info.rate_hz = d.rate_hz();
  info.skeleton.resize(static_cast<size_t>(d.skeleton_size()));
  for (int i = 0; i < d.skeleton_size(); ++i) {
    const mend::v1::Bone& b = d.skeleton(i);
    info.skeleton[static_cast<size_t>(i)] = {static_cast<int>(b.marker_a()),
                                             static_cast<int>(b.marker_b()), b.length_mm()};
  }
  out->epoch = d.epoch();
  out->units = d.units();
  return ValidateStreamInfo(info, limits, reject_cause);
}

void ToWireDescription(const streaming::StreamInfo& info, uint64_t epoch, std::string_view units,
                       mend::v1::StreamDescription* d) {
  d->set_stream_id(info.stream_id);
  for (const std::string& label : info.labels) d->add_labels(label);
  d->set_rate_hz(info.rate_hz);
  d->mutable_units()->assign(units.data(), units.size());
  for (const streaming::Bone& b : info.skeleton) {
    mend::v1::Bone* w = d->add_skeleton();
    w->set_marker_a(static_cast<uint32_t>(b.a));
    w->set_marker_b(static_cast<uint32_t>(b.b));
    w->set_length_mm(b.length_mm);
  }
  d->set_source(info.source);
  d->set_epoch(epoch);
}

Status FromWireFrame(const mend::v1::InputFrame& f, const IngestLimits& limits, IngestFrame* out,
                     std::string_view* reject_cause) {
  if (Status s = ValidateStreamId(f.stream_id(), reject_cause); !s.ok()) {
    return Status(s.code(), "frame (sequence " + std::to_string(f.sequence()) + "): " + s.message());
  }
  const int n = f.observed_size();
  if (n == 0) {
    return Fail(reject_cause, reject::kObservedCount, StatusCode::kInvalidArgument,
                FrameWhere(f.stream_id(), f.epoch(), f.sequence()) + ": no observed entries (" +
                    std::to_string(f.position_mm_size()) +
                    " position values); send one observed flag per marker, in label order");
  }
  if (n > limits.max_markers) {
    return Fail(reject_cause, reject::kOversized, StatusCode::kOutOfRange,
                FrameWhere(f.stream_id(), f.epoch(), f.sequence()) + ": " + std::to_string(n) +
                    " markers, more than the limit of " + std::to_string(limits.max_markers));
  }
  if (f.position_mm_size() != 3 * n) {
    return Fail(reject_cause, reject::kPositionCount, StatusCode::kInvalidArgument,
                FrameWhere(f.stream_id(), f.epoch(), f.sequence()) + ": " +
                    std::to_string(f.position_mm_size()) + " position_mm values for " +
                    std::to_string(n) + " observed entries (expected 3 x " + std::to_string(n) +
                    " = " + std::to_string(3 * n) + ", x y z per marker)");
  }
  if (f.residual_mm_size() != 0 && f.residual_mm_size() != n) {
    return Fail(reject_cause, reject::kResidualCount, StatusCode::kInvalidArgument,
                FrameWhere(f.stream_id(), f.epoch(), f.sequence()) + ": " +
                    std::to_string(f.residual_mm_size()) + " residual_mm values for " +
                    std::to_string(n) + " markers (send 0 or one per marker)");
  }
  out->stream_id.assign(f.stream_id());
  out->epoch = f.epoch();
  out->send_time_ns = f.send_time_ns();
  out->invalid_values = 0;
  out->invalid_residuals = 0;
  streaming::Frame& frame = out->frame;
  frame.sequence = f.sequence();
  frame.capture_time_ns = f.capture_time_ns();
  frame.position_mm.resize(3 * n);
  frame.observed.resize(static_cast<size_t>(n));
  const float* p = f.position_mm().data();
  const bool* seen = f.observed().data();
  // Narrowed once; a limit beyond float range (or inf) keeps every finite value.
  const float max_abs = limits.max_abs_position_mm >= double(std::numeric_limits<float>::max())
                            ? std::numeric_limits<float>::max()
                            : static_cast<float>(limits.max_abs_position_mm);
  for (int i = 0; i < n; ++i) {
    const float x = p[3 * i], y = p[3 * i + 1], z = p[3 * i + 2];
    bool ok = seen[i];
    // One comparison per axis rejects NaN (every comparison false), infinity
    // and absurd values alike.
    if (ok && !(std::fabs(x) <= max_abs && std::fabs(y) <= max_abs && std::fabs(z) <= max_abs)) {
      ok = false;
      ++out->invalid_values;
    }
    frame.observed[static_cast<size_t>(i)] = ok ? 1 : 0;
    // Widening float -> double is exact: this is what keeps observed values bit for bit.
    frame.position_mm[3 * i] = ok ? static_cast<double>(x) : 0.0;
    frame.position_mm[3 * i + 1] = ok ? static_cast<double>(y) : 0.0;
    frame.position_mm[3 * i + 2] = ok ? static_cast<double>(z) : 0.0;
  }
  const int r = f.residual_mm_size();
  frame.residual_mm.resize(r);
  for (int i = 0; i < r; ++i) {
    const float v = f.residual_mm(i);
    if (std::isfinite(v)) {
      frame.residual_mm[i] = static_cast<double>(v);
    } else {
      frame.residual_mm[i] = 0.0;
      ++out->invalid_residuals;
    }
  }
  return Status::Ok();
}

Status CheckFrameShape(std::string_view stream_id, uint64_t epoch, const streaming::Frame& frame,
                       std::string_view* reject_cause) {
  const int n = frame.marker_count();
  auto where = [&] { return FrameWhere(stream_id, epoch, frame.sequence); };
  if (n == 0) {
    return Fail(reject_cause, reject::kObservedCount, StatusCode::kInvalidArgument,
                where() + ": no markers (observed is empty)");
  }
  if (frame.position_mm.size() != 3 * n) {
    return Fail(reject_cause, reject::kPositionCount, StatusCode::kInvalidArgument,
                where() + ": " + std::to_string(frame.position_mm.size()) +
                    " position_mm values for " + std::to_string(n) + " markers (expected " +
                    std::to_string(3 * n) + ")");
  }
  return CheckCount(static_cast<int>(frame.residual_mm.size()), n, "residual_mm",
                    reject::kResidualCount, where, reject_cause);
}

Status FromWireRepaired(const mend::v1::RepairedFrame& f, PublishedFrame* out,
                        std::string_view* reject_cause) {
  if (Status s = ValidateStreamId(f.stream_id(), reject_cause); !s.ok()) {
    return Status(s.code(), "repaired frame: " + s.message());
  }
  auto where = [&] { return "repaired " + FrameWhere(f.stream_id(), f.epoch(), f.sequence()); };
  const int n = f.state_size();
  if (n == 0) {
    return Fail(reject_cause, reject::kStateCount, StatusCode::kInvalidArgument,
                where() + ": no marker states");
  }
  if (f.position_mm_size() != 3 * n) {
    return Fail(reject_cause, reject::kPositionCount, StatusCode::kInvalidArgument,
                where() + ": " + std::to_string(f.position_mm_size()) + " position_mm values for " +
                    std::to_string(n) + " markers (expected " + std::to_string(3 * n) + ")");
  }
  if (Status s = CheckCount(f.error_mm_size(), n, "error_mm", reject::kErrorCount, where,
                            reject_cause);
      !s.ok()) {
    return s;
  }
  if (Status s = CheckCount(f.residual_mm_size(), n, "residual_mm", reject::kResidualCount, where,
                            reject_cause);
      !s.ok()) {
    return s;
  }
  out->stream_id.assign(f.stream_id());
  out->epoch = f.epoch();
  out->send_time_ns = f.send_time_ns();
  const mend::v1::Timing& t = f.timing();
  out->timing = {t.receive_time_ns(), t.publish_time_ns(), t.decode_ns(),
                 t.fill_ns(),         t.encode_ns(),       t.held_frames(),
                 t.release_receive_time_ns()};
  streaming::RepairedFrame& r = out->frame;
  r.deadline_missed = f.deadline_missed();
  r.input.sequence = f.sequence();
  r.input.capture_time_ns = f.capture_time_ns();
  r.input.position_mm.resize(3 * n);
  r.input.observed.resize(static_cast<size_t>(n));
  r.position_mm.resize(3 * n);
  r.state.resize(static_cast<size_t>(n));
  r.error_mm.resize(n);
  const float* p = f.position_mm().data();
  for (int i = 0; i < n; ++i) {
    Result<streaming::MarkerState> state = FromWire(f.state(i));
    if (!state.ok()) {
      return Fail(reject_cause, reject::kBadState, StatusCode::kInvalidArgument,
                  where() + ": marker " + std::to_string(i) + ": " + state.status().message());
    }
    r.state[static_cast<size_t>(i)] = *state;
    const bool seen = *state == streaming::MarkerState::kObserved;
    r.input.observed[static_cast<size_t>(i)] = seen ? 1 : 0;
    for (int k = 0; k < 3; ++k) {
      const double v = static_cast<double>(p[3 * i + k]);
      r.position_mm[3 * i + k] = v;
      r.input.position_mm[3 * i + k] = seen ? v : 0.0;
    }
    r.error_mm[i] = f.error_mm_size() ? f.error_mm(i) : 0.0f;
  }
  r.input.residual_mm.resize(f.residual_mm_size());
  for (int i = 0; i < f.residual_mm_size(); ++i) {
    r.input.residual_mm[i] = static_cast<double>(f.residual_mm(i));
  }
  return Status::Ok();
}

template <typename T>
T* Emplace(std::variant<Description, IngestFrame, EndOfStream>* v) {
  if (T* p = std::get_if<T>(v)) return p;
  return &v->template emplace<T>();
}
template <typename T>
T* Emplace(std::variant<PublishedFrame, Description, StreamEnded>* v) {
  if (T* p = std::get_if<T>(v)) return p;
  return &v->template emplace<T>();
}

}  // namespace

Status IngestLimits::Validate() const {
  if (max_message_bytes == 0 || max_message_bytes > static_cast<size_t>(INT_MAX)) {
    return Status::InvalidArgument("IngestLimits.max_message_bytes must be in 1..2^31-1, got " +
                                   std::to_string(max_message_bytes));
  }
  if (max_markers < 1) {
    return Status::InvalidArgument("IngestLimits.max_markers must be >= 1, got " +
                                   std::to_string(max_markers));
  }
  if (max_label_bytes < 1) {
    return Status::InvalidArgument("IngestLimits.max_label_bytes must be >= 1");
  }
  if (max_bones < 0) {
    return Status::InvalidArgument("IngestLimits.max_bones must be >= 0, got " +
                                   std::to_string(max_bones));
  }
  if (!(max_abs_position_mm > 0.0)) {
    return Status::InvalidArgument("IngestLimits.max_abs_position_mm must be > 0, got " +
                                   std::to_string(max_abs_position_mm));
  }
  return Status::Ok();
}

Status ValidateStreamId(std::string_view stream_id, std::string_view* reject_cause) {
  if (stream_id.empty()) {
    return Fail(reject_cause, reject::kEmptyStreamId, StatusCode::kInvalidArgument,
                "stream_id is empty; every message names its stream with a non-empty id");
  }
  if (stream_id.size() > kMaxStreamIdBytes) {
    return Fail(reject_cause, reject::kLongStreamId, StatusCode::kInvalidArgument,
                "stream_id " + Quote(stream_id) + " is " + std::to_string(stream_id.size()) +
                    " bytes; the limit is " + std::to_string(kMaxStreamIdBytes));
  }
  return Status::Ok();
}

Status ValidateStreamInfo(const streaming::StreamInfo& info, const IngestLimits& limits,
                          std::string_view* reject_cause) {
  if (Status s = ValidateStreamId(info.stream_id, reject_cause); !s.ok()) {
    return Status(s.code(), "stream description: " + s.message());
  }
  const std::string where = "stream description " + Quote(info.stream_id);
  const int n = info.marker_count();
  if (n == 0) {
    return Fail(reject_cause, reject::kNoLabels, StatusCode::kInvalidArgument,
                where + ": no labels; list one label per marker, in frame order");
  }
  if (n > limits.max_markers) {
    return Fail(reject_cause, reject::kOversized, StatusCode::kOutOfRange,
                where + ": " + std::to_string(n) + " labels, more than the limit of " +
                    std::to_string(limits.max_markers) + " markers");
  }
  if (static_cast<int64_t>(info.skeleton.size()) > limits.max_bones) {
    return Fail(reject_cause, reject::kOversized, StatusCode::kOutOfRange,
                where + ": " + std::to_string(info.skeleton.size()) +
                    " bones, more than the limit of " + std::to_string(limits.max_bones));
  }
  if (info.source.size() > limits.max_source_bytes) {
    return Fail(reject_cause, reject::kOversized, StatusCode::kOutOfRange,
                where + ": source is " + std::to_string(info.source.size()) +
                    " bytes, more than the limit of " + std::to_string(limits.max_source_bytes));
  }
  if (!(std::isfinite(info.rate_hz) && info.rate_hz > 0.0)) {
    return Fail(reject_cause, reject::kBadRate, StatusCode::kInvalidArgument,
                where + ": rate_hz is " + std::to_string(info.rate_hz) +
                    "; send the nominal capture rate, a finite number > 0");
  }
  std::unordered_set<std::string_view> seen;
  seen.reserve(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const std::string& label = info.labels[static_cast<size_t>(i)];
    if (label.size() > limits.max_label_bytes) {
      return Fail(reject_cause, reject::kOversized, StatusCode::kOutOfRange,
                  where + ": label " + std::to_string(i) + " is " + std::to_string(label.size()) +
                      " bytes, more than the limit of " + std::to_string(limits.max_label_bytes));
    }
    if (!seen.insert(label).second) {
      return Fail(reject_cause, reject::kDuplicateLabel, StatusCode::kInvalidArgument,
                  where + ": label " + Quote(label) + " appears more than once (again at index " +
                      std::to_string(i) + "); labels must be unique");
    }
  }
  for (size_t k = 0; k < info.skeleton.size(); ++k) {
    const streaming::Bone& b = info.skeleton[k];
    auto bone = [&] {
      return where + ": bone " + std::to_string(k) + " (" + std::to_string(b.a) + ", " +
             std::to_string(b.b) + ")";
    };
    if (b.a < 0 || b.a >= n || b.b < 0 || b.b >= n) {
      return Fail(reject_cause, reject::kBadSkeleton, StatusCode::kInvalidArgument,
                  bone() + " refers outside the " + std::to_string(n) +
                      " labels (indices are 0-based into labels)");
    }
    if (b.a == b.b) {
      return Fail(reject_cause, reject::kBadSkeleton, StatusCode::kInvalidArgument,
                  bone() + " joins a marker to itself");
    }
    if (!(std::isfinite(b.length_mm) && b.length_mm >= 0.0)) {
      return Fail(reject_cause, reject::kBadSkeleton, StatusCode::kInvalidArgument,
                  bone() + " has length_mm " + std::to_string(b.length_mm) +
                      "; send a finite length >= 0 (0 = unknown)");
    }
  }
  return Status::Ok();
}

Status CheckFrameAgainst(const streaming::StreamInfo& info, const streaming::Frame& frame,
                         std::string_view* reject_cause) {
  const int markers = info.marker_count();
  if (frame.marker_count() != markers) {
    return Fail(reject_cause, reject::kMarkerCount, StatusCode::kInvalidArgument,
                "frame of stream " + Quote(info.stream_id) + " (sequence " +
                    std::to_string(frame.sequence) + "): " + std::to_string(frame.marker_count()) +
                    " markers, but the stream's description has " + std::to_string(markers) +
                    " labels; send a new description (with a new epoch) when the marker set "
                    "changes");
  }
  auto where = [&] {
    return "frame of stream " + Quote(info.stream_id) + " (sequence " +
           std::to_string(frame.sequence) + ")";
  };
  if (frame.position_mm.size() != 3 * markers) {
    return Fail(reject_cause, reject::kPositionCount, StatusCode::kInvalidArgument,
                where() + ": " + std::to_string(frame.position_mm.size()) +
                    " position_mm values for " + std::to_string(markers) + " markers (expected " +
                    std::to_string(3 * markers) + ")");
  }
  return CheckCount(static_cast<int>(frame.residual_mm.size()), markers, "residual_mm",
                    reject::kResidualCount, where, reject_cause);
}

// ---- ingest decode ----

IngestDecoder::IngestDecoder(IngestLimits limits)
    : limits_(limits),
      initial_block_(new char[kArenaInitialBlockBytes]),
      arena_(MakeArena(initial_block_.get())) {}

IngestDecoder::~IngestDecoder() = default;

Status IngestDecoder::DecodeInto(const void* data, size_t size, Ingest* out,
                                 std::string_view* reject_cause) {
  if (size > limits_.max_message_bytes) {
    return Fail(reject_cause, reject::kOversized, StatusCode::kOutOfRange,
                "ingest message of " + std::to_string(size) + " bytes, more than the limit of " +
                    std::to_string(limits_.max_message_bytes));
  }
  if (size > 0 && data == nullptr) {
    return Fail(reject_cause, reject::kMalformed, StatusCode::kInvalidArgument,
                "ingest message: null data with size " + std::to_string(size));
  }
  // The message and everything it owns live in the arena; Reset() on every exit
  // path hands the initial block back without touching the heap.
  struct ResetOnExit {
    pb::Arena* arena;
    ~ResetOnExit() { arena->Reset(); }
  } reset{arena_.get()};
  auto* message = pb::Arena::CreateMessage<mend::v1::IngestMessage>(arena_.get());
  if (!message->ParseFromArray(data, static_cast<int>(size))) {
    return Fail(reject_cause, reject::kMalformed, StatusCode::kCorrupt,
                "ingest message of " + std::to_string(size) +
                    " bytes does not parse as mend.v1.IngestMessage (truncated, or not a mend "
                    "ingest message)");
  }
  switch (message->body_case()) {
    case mend::v1::IngestMessage::kDescription:
      return FromWireDescription(message->description(), limits_, Emplace<Description>(out),
                                 reject_cause);
    case mend::v1::IngestMessage::kFrame:
      return FromWireFrame(message->frame(), limits_, Emplace<IngestFrame>(out), reject_cause);
    case mend::v1::IngestMessage::kEnd: {
      const mend::v1::EndOfStream& e = message->end();
      if (Status s = ValidateStreamId(e.stream_id(), reject_cause); !s.ok()) {
        return Status(s.code(), "end of stream: " + s.message());
      }
      EndOfStream* end = Emplace<EndOfStream>(out);
      end->stream_id.assign(e.stream_id());
      end->epoch = e.epoch();
      end->last_sequence = e.last_sequence();
      return Status::Ok();
    }
    case mend::v1::IngestMessage::BODY_NOT_SET:
      break;
  }
  return Fail(reject_cause, reject::kEmptyMessage, StatusCode::kInvalidArgument,
              "ingest message of " + std::to_string(size) +
                  " bytes has no body (set one of description, frame, end)");
}

Result<Ingest> DecodeIngest(const void* data, size_t size, const IngestLimits& limits,
                            std::string_view* reject_cause) {
  IngestDecoder decoder(limits);
  Ingest out;
  if (Status s = decoder.DecodeInto(data, size, &out, reject_cause); !s.ok()) return s;
  return out;
}

// ---- ingest encode ----

IngestEncoder::IngestEncoder() = default;
IngestEncoder::~IngestEncoder() = default;

Status IngestEncoder::EncodeDescription(const streaming::StreamInfo& info, uint64_t epoch,
                                        std::string* out, std::string_view units) {
  return proto::EncodeDescription(info, epoch, out, units);
}

Status IngestEncoder::EncodeFrame(std::string_view stream_id, uint64_t epoch,
                                  const streaming::Frame& frame, int64_t send_time_ns,
                                  std::string* out) {
  if (Status s = ValidateStreamId(stream_id); !s.ok()) return s;
  if (Status s = CheckFrameShape(stream_id, epoch, frame, nullptr); !s.ok()) return s;
  const int n = frame.marker_count();
  // Every field is overwritten, never Clear()ed, so repeated fields and the
  // stream id keep their capacity from frame to frame.
  mend::v1::InputFrame* f = frame_message_.mutable_frame();
  f->mutable_stream_id()->assign(stream_id.data(), stream_id.size());
  f->set_epoch(epoch);
  f->set_sequence(frame.sequence);
  f->set_capture_time_ns(frame.capture_time_ns);
  f->set_send_time_ns(send_time_ns);
  auto* position = f->mutable_position_mm();
  position->Resize(3 * n, 0.0f);
  auto* observed = f->mutable_observed();
  observed->Resize(n, false);
  float* p = position->mutable_data();
  bool* o = observed->mutable_data();
  for (int i = 0; i < n; ++i) {
    const bool seen = frame.observed[static_cast<size_t>(i)] != 0;
    o[i] = seen;
    for (int k = 0; k < 3; ++k) p[3 * i + k] = seen ? NarrowToFloat(frame.position_mm[3 * i + k]) : 0.0f;
  }
  auto* residual = f->mutable_residual_mm();
  const int r = static_cast<int>(frame.residual_mm.size());
  residual->Resize(r, 0.0f);
  for (int i = 0; i < r; ++i) residual->Set(i, NarrowToFloat(frame.residual_mm[i]));
  return Serialize(frame_message_, out);
}

Status IngestEncoder::EncodeEnd(std::string_view stream_id, uint64_t epoch,
                                uint64_t last_sequence, std::string* out) {
  return proto::EncodeEnd(stream_id, epoch, last_sequence, out);
}

Status EncodeDescription(const streaming::StreamInfo& info, uint64_t epoch, std::string* out,
                         std::string_view units) {
  if (Status s = CheckUnits(units, info.stream_id, nullptr); !s.ok()) return s;
  if (Status s = ValidateStreamInfo(info); !s.ok()) return s;
  mend::v1::IngestMessage message;
  ToWireDescription(info, epoch, units, message.mutable_description());
  return Serialize(message, out);
}

Status EncodeFrame(std::string_view stream_id, uint64_t epoch, const streaming::Frame& frame,
                   int64_t send_time_ns, std::string* out) {
  IngestEncoder encoder;
  return encoder.EncodeFrame(stream_id, epoch, frame, send_time_ns, out);
}

Status EncodeEnd(std::string_view stream_id, uint64_t epoch, uint64_t last_sequence,
                 std::string* out) {
  if (Status s = ValidateStreamId(stream_id); !s.ok()) return s;
  mend::v1::IngestMessage message;
  mend::v1::EndOfStream* e = message.mutable_end();
  e->mutable_stream_id()->assign(stream_id.data(), stream_id.size());
  e->set_epoch(epoch);
  e->set_last_sequence(last_sequence);
  return Serialize(message, out);
}

// ---- publish encode ----

PublishEncoder::PublishEncoder() = default;
PublishEncoder::~PublishEncoder() = default;

Status PublishEncoder::EncodeRepaired(std::string_view stream_id, uint64_t epoch,
                                      const streaming::RepairedFrame& frame, int64_t send_time_ns,
                                      const PublishTiming& timing, std::string* out) {
  if (Status s = ValidateStreamId(stream_id); !s.ok()) return s;
  const int n = static_cast<int>(frame.state.size());
  const std::string_view kWhat = "repaired frame";
  if (n == 0 || frame.position_mm.size() != 3 * n ||
      (frame.error_mm.size() != 0 && frame.error_mm.size() != n) ||
      (frame.input.residual_mm.size() != 0 && frame.input.residual_mm.size() != n)) {
    return Status::InvalidArgument(
        std::string(kWhat) + " of stream " + Quote(stream_id) + " (sequence " +
        std::to_string(frame.input.sequence) + "): sizes disagree: " + std::to_string(n) +
        " states, " + std::to_string(frame.position_mm.size()) + " position values (expected 3 x states), " +
        std::to_string(frame.error_mm.size()) + " errors and " +
        std::to_string(frame.input.residual_mm.size()) + " residuals (expected 0 or one per marker)");
  }
  // Overwrite every field (never Clear()) so capacity is reused frame to frame.
  mend::v1::RepairedFrame* f = frame_message_.mutable_frame();
  f->mutable_stream_id()->assign(stream_id.data(), stream_id.size());
  f->set_epoch(epoch);
  f->set_sequence(frame.input.sequence);
  f->set_capture_time_ns(frame.input.capture_time_ns);
  f->set_send_time_ns(send_time_ns);
  f->set_deadline_missed(frame.deadline_missed);
  auto* position = f->mutable_position_mm();
  position->Resize(3 * n, 0.0f);
  auto* state = f->mutable_state();
  state->Resize(n, 0);
  auto* error = f->mutable_error_mm();
  error->Resize(n, 0.0f);
  float* p = position->mutable_data();
  int* st = state->mutable_data();
  float* e = error->mutable_data();
  for (int i = 0; i < n; ++i) {
    const streaming::MarkerState s = frame.state[static_cast<size_t>(i)];
    st[i] = static_cast<int>(ToWire(s));
    const bool has_value = s != streaming::MarkerState::kUnrecoverable;
    for (int k = 0; k < 3; ++k) {
      p[3 * i + k] = has_value ? NarrowToFloat(frame.position_mm[3 * i + k]) : 0.0f;
    }
    e[i] = frame.error_mm.size() ? frame.error_mm[i] : 0.0f;
  }
  auto* residual = f->mutable_residual_mm();
  const int r = static_cast<int>(frame.input.residual_mm.size());
  residual->Resize(r, 0.0f);
  for (int i = 0; i < r; ++i) residual->Set(i, NarrowToFloat(frame.input.residual_mm[i]));
  mend::v1::Timing* t = f->mutable_timing();
  t->set_receive_time_ns(timing.receive_time_ns);
  t->set_publish_time_ns(timing.publish_time_ns);
  t->set_decode_ns(timing.decode_ns);
  t->set_fill_ns(timing.fill_ns);
  t->set_encode_ns(timing.encode_ns);
  t->set_held_frames(timing.held_frames);
  t->set_release_receive_time_ns(timing.release_receive_time_ns);
  return Serialize(frame_message_, out);
}

Status PublishEncoder::EncodeDescription(const streaming::StreamInfo& info, uint64_t epoch,
                                         std::string* out) {
  return EncodePublishedDescription(info, epoch, out);
}

Status PublishEncoder::EncodeEnded(const StreamEnded& ended, std::string* out) {
  return EncodeStreamEnded(ended, out);
}

Status EncodeRepaired(std::string_view stream_id, uint64_t epoch,
                      const streaming::RepairedFrame& frame, int64_t send_time_ns,
                      const PublishTiming& timing, std::string* out) {
  PublishEncoder encoder;
  return encoder.EncodeRepaired(stream_id, epoch, frame, send_time_ns, timing, out);
}

Status EncodePublishedDescription(const streaming::StreamInfo& info, uint64_t epoch,
                                  std::string* out) {
  if (Status s = ValidateStreamInfo(info); !s.ok()) return s;
  mend::v1::PublishMessage message;
  ToWireDescription(info, epoch, "mm", message.mutable_description());
  return Serialize(message, out);
}

Status EncodeStreamEnded(const StreamEnded& ended, std::string* out) {
  if (Status s = ValidateStreamId(ended.stream_id); !s.ok()) return s;
  mend::v1::PublishMessage message;
  mend::v1::StreamEnded* e = message.mutable_ended();
  e->set_stream_id(ended.stream_id);
  e->set_epoch(ended.epoch);
  e->set_frames_published(ended.frames_published);
  e->set_reason(ended.reason);
  return Serialize(message, out);
}

// ---- publish decode ----

PublishDecoder::PublishDecoder()
    : initial_block_(new char[kArenaInitialBlockBytes]),
      arena_(MakeArena(initial_block_.get())) {}

PublishDecoder::~PublishDecoder() = default;

Status PublishDecoder::DecodeInto(const void* data, size_t size, Publish* out,
                                  std::string_view* reject_cause) {
  if (size > static_cast<size_t>(INT_MAX) || (size > 0 && data == nullptr)) {
    return Fail(reject_cause, reject::kOversized, StatusCode::kOutOfRange,
                "publish message of " + std::to_string(size) + " bytes is too large");
  }
  struct ResetOnExit {
    pb::Arena* arena;
    ~ResetOnExit() { arena->Reset(); }
  } reset{arena_.get()};
  auto* message = pb::Arena::CreateMessage<mend::v1::PublishMessage>(arena_.get());
  if (!message->ParseFromArray(data, static_cast<int>(size))) {
    return Fail(reject_cause, reject::kMalformed, StatusCode::kCorrupt,
                "publish message of " + std::to_string(size) +
                    " bytes does not parse as mend.v1.PublishMessage");
  }
  switch (message->body_case()) {
    case mend::v1::PublishMessage::kFrame:
      return FromWireRepaired(message->frame(), Emplace<PublishedFrame>(out), reject_cause);
    case mend::v1::PublishMessage::kDescription:
      return FromWireDescription(message->description(), IngestLimits{},
                                 Emplace<Description>(out), reject_cause);
    case mend::v1::PublishMessage::kEnded: {
      const mend::v1::StreamEnded& e = message->ended();
      if (Status s = ValidateStreamId(e.stream_id(), reject_cause); !s.ok()) {
        return Status(s.code(), "stream ended: " + s.message());
      }
      StreamEnded* ended = Emplace<StreamEnded>(out);
      ended->stream_id.assign(e.stream_id());
      ended->epoch = e.epoch();
      ended->frames_published = e.frames_published();
      ended->reason.assign(e.reason());
      return Status::Ok();
    }
    case mend::v1::PublishMessage::BODY_NOT_SET:
      break;
  }
  return Fail(reject_cause, reject::kEmptyMessage, StatusCode::kInvalidArgument,
              "publish message of " + std::to_string(size) + " bytes has no body");
}

Result<Publish> DecodePublish(const void* data, size_t size, std::string_view* reject_cause) {
  PublishDecoder decoder;
  Publish out;
  if (Status s = decoder.DecodeInto(data, size, &out, reject_cause); !s.ok()) return s;
  return out;
}

// ---- control ----

Status EncodeStatusRequest(std::string_view stream_id, std::string* out, std::string_view token) {
  mend::v1::ControlRequest request;
  request.mutable_status()->mutable_stream_id()->assign(stream_id.data(), stream_id.size());
  request.mutable_token()->assign(token.data(), token.size());
  return Serialize(request, out);
}

Status EncodeResetRequest(std::string_view stream_id, std::string* out, std::string_view token) {
  if (Status s = ValidateStreamId(stream_id); !s.ok()) return Status(s.code(), "reset: " + s.message());
  mend::v1::ControlRequest request;
  request.mutable_reset()->mutable_stream_id()->assign(stream_id.data(), stream_id.size());
  request.mutable_token()->assign(token.data(), token.size());
  return Serialize(request, out);
}

Result<mend::v1::ControlRequest> DecodeControlRequest(const void* data, size_t size) {
  if (size > static_cast<size_t>(INT_MAX)) return Status::OutOfRange("control request too large");
  mend::v1::ControlRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) {
    return Status::Corrupt("control request of " + std::to_string(size) +
                           " bytes does not parse as mend.v1.ControlRequest");
  }
  if (request.body_case() == mend::v1::ControlRequest::BODY_NOT_SET) {
    return Status::InvalidArgument("control request has no body (set status or reset)");
  }
  return request;
}

Status EncodeControlReply(const mend::v1::ControlReply& reply, std::string* out) {
  return Serialize(reply, out);
}

Result<mend::v1::ControlReply> DecodeControlReply(const void* data, size_t size) {
  if (size > static_cast<size_t>(INT_MAX)) return Status::OutOfRange("control reply too large");
  mend::v1::ControlReply reply;
  if (!reply.ParseFromArray(data, static_cast<int>(size))) {
    return Status::Corrupt("control reply of " + std::to_string(size) +
                           " bytes does not parse as mend.v1.ControlReply");
  }
  return reply;
}

// ---- enums ----

mend::v1::MarkerState ToWire(streaming::MarkerState s) {
  switch (s) {
    case streaming::MarkerState::kObserved: return mend::v1::MARKER_STATE_OBSERVED;
    case streaming::MarkerState::kFilled: return mend::v1::MARKER_STATE_FILLED;
    case streaming::MarkerState::kPredicted: return mend::v1::MARKER_STATE_PREDICTED;
    case streaming::MarkerState::kUnrecoverable: return mend::v1::MARKER_STATE_UNRECOVERABLE;
  }
  return mend::v1::MARKER_STATE_UNRECOVERABLE;
}

Result<streaming::MarkerState> FromWire(int wire_state) {
  switch (wire_state) {
    case mend::v1::MARKER_STATE_OBSERVED: return streaming::MarkerState::kObserved;
    case mend::v1::MARKER_STATE_FILLED: return streaming::MarkerState::kFilled;
    case mend::v1::MARKER_STATE_PREDICTED: return streaming::MarkerState::kPredicted;
    case mend::v1::MARKER_STATE_UNRECOVERABLE: return streaming::MarkerState::kUnrecoverable;
    default: break;
  }
  return Status::InvalidArgument("unknown marker state " + std::to_string(wire_state) +
                                 " (mend.v1.MarkerState has 0..3; is the publisher newer?)");
}

}  // namespace mend::proto
