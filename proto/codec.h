// The codec between the wire schema (mend.v1, proto/mend/v1/mend.proto) and
// the library's streaming types (streaming/motion.h). It is the only place in
// mend that converts between the two: the daemon decodes ingest messages and
// encodes publish messages with it, the client library does the reverse.
//
// Contract on values ("observed values are float32-exact"):
//   Positions, residuals and errors travel as float32; the library holds
//   double. A float32 widened to double and narrowed back is the same float32
//   bit for bit, so an observed position survives producer -> mendd ->
//   subscriber exactly, and the observed entries of a RepairedFrame decoded by
//   a subscriber equal the values the producer put on the wire. A producer
//   whose doubles are not float32 values (e.g. computed in double) gets them
//   rounded to the nearest float32 once, at EncodeFrame; from then on they are
//   exact. Filled/predicted values are rounded to float32 when mendd encodes.
//
// Missing markers (STYLE.md: never NaN inside the library):
//   InputFrame.observed is the mask. On decode, a marker flagged observed whose
//   x, y or z is NaN, infinite or absurd (|value| > IngestLimits::
//   max_abs_position_mm, default 1e6 mm = 1 km: no capture volume is that
//   large, and one such value would wreck a low-rank fill) becomes missing
//   (observed = 0, position 0) and is counted in IngestFrame::invalid_values;
//   the frame is still good. The value under a missing marker is ignored on
//   decode and written as 0 on encode. A non-finite residual becomes 0 and is counted in
//   IngestFrame::invalid_residuals.
//
// Rejections: every decode failure returns a Status whose message says what
// was wrong and what was expected, and (through the optional `reject_cause`
// out-parameter) one of the machine-readable cause strings in
// mend::proto::reject (static storage, for per-cause counters). Bytes that do
// not parse are kCorrupt; a message that parses but breaks a rule is
// kInvalidArgument; a message beyond IngestLimits is kOutOfRange.
//
// What the ingest decoder checks by itself: the message parses and has a
// body; stream ids are non-empty and at most 64 bytes; descriptions have at
// least one label, no duplicate labels, a finite rate > 0, units "mm" or "",
// bones with in-range distinct indices and finite lengths >= 0; frames have at
// least one marker, 3 position values per observed entry, and 0 or `markers`
// residuals. What it cannot check, because it needs the stream: that a
// frame's marker count equals the stream's (CheckFrameAgainst), its epoch and
// its sequence (the daemon).
//
// A valid message of another type (e.g. a serialized ControlRequest) on the
// ingest path: protobuf messages carry no type tag, so such bytes parse as an
// IngestMessage whenever the field numbers and wire types line up. A
// ControlRequest{status{stream_id: "s"}} reads as a StreamDescription with
// stream_id "s" and no labels and is rejected as "no_labels"; an empty one as
// "empty_stream_id"; bytes whose wire types do not line up are "malformed".
// The rule checks above are what keeps such bytes out.
//
// Cost and allocation: decoding and encoding are O(message size). The class
// forms (IngestDecoder, IngestEncoder, PublishEncoder, PublishDecoder) keep
// their protobuf message objects (or an arena with a preallocated block) and
// reuse the caller's output objects, so in steady state (same stream, same
// marker count) a frame costs no heap allocation, except for stream ids longer
// than the std::string small-buffer size (15 bytes) on the decode side, which
// protobuf's arena strings allocate. The free functions build temporaries
// every call: use them off the hot path.
//
// Thread safety: the free functions are thread safe. A codec object is not;
// use one per thread.
#ifndef MEND_PROTO_CODEC_H_
#define MEND_PROTO_CODEC_H_

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <variant>

#include "mend/v1/mend.pb.h"
#include "streaming/motion.h"
#include "streaming/status.h"

namespace google::protobuf {
class Arena;
}  // namespace google::protobuf

namespace mend::proto {

// Machine-readable reasons a message was rejected (values of `reject_cause`).
namespace reject {
inline constexpr std::string_view kMalformed = "malformed";            // bytes that do not parse
inline constexpr std::string_view kEmptyMessage = "empty_message";     // parses, but no body set
inline constexpr std::string_view kOversized = "oversized";            // beyond IngestLimits
inline constexpr std::string_view kEmptyStreamId = "empty_stream_id";
inline constexpr std::string_view kLongStreamId = "long_stream_id";    // > 64 bytes
inline constexpr std::string_view kNoLabels = "no_labels";
inline constexpr std::string_view kDuplicateLabel = "duplicate_label";
inline constexpr std::string_view kBadRate = "bad_rate";               // rate <= 0, NaN or inf
inline constexpr std::string_view kBadUnits = "bad_units";             // not "mm" or ""
inline constexpr std::string_view kBadSkeleton = "bad_skeleton";       // bone index/length
inline constexpr std::string_view kObservedCount = "observed_count";   // frame with no markers
inline constexpr std::string_view kPositionCount = "position_count";   // != 3 x markers
inline constexpr std::string_view kResidualCount = "residual_count";   // not 0 or markers
inline constexpr std::string_view kMarkerCount = "marker_count";       // != the stream's markers
// Publish path only (what a subscriber can see from a broken publisher).
inline constexpr std::string_view kStateCount = "state_count";         // no markers
inline constexpr std::string_view kErrorCount = "error_count";         // not 0 or markers
inline constexpr std::string_view kBadState = "bad_state";             // unknown MarkerState

// Every cause the ingest path (DecodeIngest + CheckFrameAgainst) can report,
// so a daemon can create its counters up front.
inline constexpr std::array<std::string_view, 14> kIngestCauses = {
    kMalformed,     kEmptyMessage,   kOversized,     kEmptyStreamId, kLongStreamId,
    kNoLabels,      kDuplicateLabel, kBadRate,       kBadUnits,      kBadSkeleton,
    kObservedCount, kPositionCount,  kResidualCount, kMarkerCount};
}  // namespace reject

inline constexpr size_t kMaxStreamIdBytes = 64;

// Limits on what the ingest decoder accepts (a message beyond them is
// rejected as "oversized" before any per-marker work).
struct IngestLimits {
  size_t max_message_bytes = 4u << 20;  // serialized size of one message
  int max_markers = 4096;               // labels in a description, markers in a frame
  size_t max_label_bytes = 256;         // one marker label
  int max_bones = 16384;                // skeleton entries
  size_t max_source_bytes = 1024;       // StreamDescription.source
  // An observed coordinate beyond +-this (mm) is treated as missing and
  // counted in IngestFrame::invalid_values, like NaN and infinity.
  double max_abs_position_mm = 1e6;

  // OK, or InvalidArgument naming the bad field.
  Status Validate() const;
};

// A StreamDescription (ingest or publish path).
struct Description {
  streaming::StreamInfo info;
  uint64_t epoch = 0;
  std::string units;  // as sent: "mm" or "" (both mean millimetres)
};

// An InputFrame, decoded.
struct IngestFrame {
  std::string stream_id;
  uint64_t epoch = 0;
  int64_t send_time_ns = 0;    // producer CLOCK_REALTIME at send (0 if not set)
  streaming::Frame frame;      // observed mask applied; missing markers are 0
  int invalid_values = 0;      // markers flagged observed with a NaN/inf/absurd coordinate (made missing)
  int invalid_residuals = 0;   // non-finite residuals (made 0)
};

// An EndOfStream, decoded.
struct EndOfStream {
  std::string stream_id;
  uint64_t epoch = 0;
  uint64_t last_sequence = 0;
};

using Ingest = std::variant<Description, IngestFrame, EndOfStream>;

// Timing fields of a published frame (mend.v1.Timing; see the schema).
struct PublishTiming {
  int64_t receive_time_ns = 0;
  int64_t publish_time_ns = 0;
  int64_t decode_ns = 0;
  int64_t fill_ns = 0;
  int64_t encode_ns = 0;
  uint32_t held_frames = 0;
  int64_t release_receive_time_ns = 0;  // 0: released by an end, reset or shutdown
};

// A RepairedFrame as a subscriber decodes it. frame.input is rebuilt from the
// wire: input.observed is (state == kObserved), input.position_mm holds the
// observed positions (0 elsewhere), input.residual_mm the residuals as sent.
// frame.error_mm has `markers` entries (zeros if the publisher sent none).
struct PublishedFrame {
  std::string stream_id;
  uint64_t epoch = 0;
  int64_t send_time_ns = 0;  // producer's, as mendd received it
  PublishTiming timing;
  streaming::RepairedFrame frame;
};

// A StreamEnded, decoded.
struct StreamEnded {
  std::string stream_id;
  uint64_t epoch = 0;
  uint64_t frames_published = 0;
  std::string reason;
};

using Publish = std::variant<PublishedFrame, Description, StreamEnded>;

// ---- validation shared by encoders and decoders ----

// Checks `stream_id` (non-empty, <= 64 bytes).
Status ValidateStreamId(std::string_view stream_id, std::string_view* reject_cause = nullptr);
// Checks a description the way DecodeIngest does (labels, rate, skeleton, limits).
Status ValidateStreamInfo(const streaming::StreamInfo& info, const IngestLimits& limits = {},
                          std::string_view* reject_cause = nullptr);
// Checks a decoded (or to-be-encoded) frame against its stream: marker count
// ("marker_count"), 3 x markers positions ("position_count"), 0 or markers
// residuals ("residual_count"). InvalidArgument naming stream, sequence and
// the counts.
Status CheckFrameAgainst(const streaming::StreamInfo& info, const streaming::Frame& frame,
                         std::string_view* reject_cause = nullptr);

// ---- ingest path: producer encodes, mendd decodes ----

// Decodes one ingest message. Reuses an arena with a preallocated block and
// the storage of *out when *out already holds the same alternative.
class IngestDecoder {
 public:
  explicit IngestDecoder(IngestLimits limits = {});
  ~IngestDecoder();
  IngestDecoder(const IngestDecoder&) = delete;
  IngestDecoder& operator=(const IngestDecoder&) = delete;

  // On failure *out is unspecified and *reject_cause (if given) is set.
  Status DecodeInto(const void* data, size_t size, Ingest* out,
                    std::string_view* reject_cause = nullptr);
  const IngestLimits& limits() const { return limits_; }

 private:
  IngestLimits limits_;
  std::unique_ptr<char[]> initial_block_;
  std::unique_ptr<google::protobuf::Arena> arena_;
};

Result<Ingest> DecodeIngest(const void* data, size_t size, const IngestLimits& limits = {},
                            std::string_view* reject_cause = nullptr);

// Encodes ingest messages into *out (its previous contents are replaced and
// its capacity reused). Encoders validate what they encode (same rules as the
// decoder), so a producer learns of a bad description before mendd drops it.
class IngestEncoder {
 public:
  IngestEncoder();
  ~IngestEncoder();
  IngestEncoder(const IngestEncoder&) = delete;
  IngestEncoder& operator=(const IngestEncoder&) = delete;

  // `units` must be "mm" or "".
  Status EncodeDescription(const streaming::StreamInfo& info, uint64_t epoch, std::string* out,
                           std::string_view units = "mm");
  // Frame positions are narrowed to float32 (see the contract above); missing
  // markers are sent as 0.
  Status EncodeFrame(std::string_view stream_id, uint64_t epoch, const streaming::Frame& frame,
                     int64_t send_time_ns, std::string* out);
  Status EncodeEnd(std::string_view stream_id, uint64_t epoch, uint64_t last_sequence,
                   std::string* out);

 private:
  mend::v1::IngestMessage frame_message_;  // body is always `frame`; never Clear()ed
};

Status EncodeDescription(const streaming::StreamInfo& info, uint64_t epoch, std::string* out,
                         std::string_view units = "mm");
Status EncodeFrame(std::string_view stream_id, uint64_t epoch, const streaming::Frame& frame,
                   int64_t send_time_ns, std::string* out);
Status EncodeEnd(std::string_view stream_id, uint64_t epoch, uint64_t last_sequence,
                 std::string* out);

// ---- publish path: mendd encodes, subscribers decode ----

class PublishEncoder {
 public:
  PublishEncoder();
  ~PublishEncoder();
  PublishEncoder(const PublishEncoder&) = delete;
  PublishEncoder& operator=(const PublishEncoder&) = delete;

  // Sizes must agree (position 3 x state, error 0 or markers, input residual 0
  // or markers): InvalidArgument otherwise (a bug in the caller). Positions of
  // kUnrecoverable markers are written as 0.
  Status EncodeRepaired(std::string_view stream_id, uint64_t epoch,
                        const streaming::RepairedFrame& frame, int64_t send_time_ns,
                        const PublishTiming& timing, std::string* out);
  Status EncodeDescription(const streaming::StreamInfo& info, uint64_t epoch, std::string* out);
  Status EncodeEnded(const StreamEnded& ended, std::string* out);

 private:
  mend::v1::PublishMessage frame_message_;  // body is always `frame`; never Clear()ed
};

Status EncodeRepaired(std::string_view stream_id, uint64_t epoch,
                      const streaming::RepairedFrame& frame, int64_t send_time_ns,
                      const PublishTiming& timing, std::string* out);
Status EncodePublishedDescription(const streaming::StreamInfo& info, uint64_t epoch,
                                  std::string* out);
Status EncodeStreamEnded(const StreamEnded& ended, std::string* out);

// Decodes one PublishMessage (the second part of a publish message). Checks
// counts and states; the description rules are those of ValidateStreamInfo
// with default limits.
class PublishDecoder {
 public:
  PublishDecoder();
  ~PublishDecoder();
  PublishDecoder(const PublishDecoder&) = delete;
  PublishDecoder& operator=(const PublishDecoder&) = delete;

  Status DecodeInto(const void* data, size_t size, Publish* out,
                    std::string_view* reject_cause = nullptr);

 private:
  std::unique_ptr<char[]> initial_block_;
  std::unique_ptr<google::protobuf::Arena> arena_;
};

Result<Publish> DecodePublish(const void* data, size_t size,
                              std::string_view* reject_cause = nullptr);

// ---- control socket ----
// Control messages have no streaming counterpart, so these speak mend::v1
// types directly; they exist so serialization errors are Status everywhere.

Status EncodeStatusRequest(std::string_view stream_id, std::string* out,
                           std::string_view token = {});
Status EncodeResetRequest(std::string_view stream_id, std::string* out,
                          std::string_view token = {});
// Corrupt if the bytes do not parse, InvalidArgument if no body is set.
Result<mend::v1::ControlRequest> DecodeControlRequest(const void* data, size_t size);
Status EncodeControlReply(const mend::v1::ControlReply& reply, std::string* out);
// Corrupt if the bytes do not parse. (ok = false replies decode fine.)
Result<mend::v1::ControlReply> DecodeControlReply(const void* data, size_t size);

// Conversions between enums.
mend::v1::MarkerState ToWire(streaming::MarkerState s);
// InvalidArgument (cause "bad_state") for values outside the enum.
Result<streaming::MarkerState> FromWire(int wire_state);

}  // namespace mend::proto

#endif  // MEND_PROTO_CODEC_H_
