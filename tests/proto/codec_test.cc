#include "proto/codec.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <new>
#include <random>
#include <string>
#include <vector>

#include "mend/v1/mend.pb.h"
#include "streaming/motion.h"

// Counts heap allocations while enabled, to check the steady-state hot path.
namespace {
std::atomic<bool> g_count_allocations{false};
std::atomic<long> g_allocations{0};
}  // namespace

// GCC sees the replaced new/delete pair as malloc/free after inlining.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(size_t size) {
  if (g_count_allocations.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }
void operator delete[](void* p, size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace mend::proto {
namespace {

using streaming::Frame;
using streaming::MarkerState;
using streaming::RepairedFrame;
using streaming::StreamInfo;

StreamInfo MakeInfo(int markers, std::string id = "85_02") {
  StreamInfo info;
  info.stream_id = std::move(id);
  info.source = "codec test";
  for (int i = 0; i < markers; ++i) info.labels.push_back("Male:M" + std::to_string(i));
  info.rate_hz = 120.0;
  if (markers >= 3) info.skeleton = {{0, 1, 123.5}, {1, 2, 0.0}};
  return info;
}

// Positions that are float32 values (what a capture system sends), with some
// markers missing, and values that stress exactness: -0, denormals, extremes.
Frame MakeFrame(int markers, uint64_t sequence, uint32_t seed, bool residuals = true) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coord(-3000.0f, 3000.0f);
  Frame f;
  f.sequence = sequence;
  f.capture_time_ns = static_cast<int64_t>(sequence) * 8'333'333;
  f.position_mm = Eigen::VectorXd::Zero(3 * markers);
  f.observed.assign(static_cast<size_t>(markers), 1);
  for (int i = 0; i < markers; ++i) {
    if (rng() % 5 == 0) {
      f.observed[static_cast<size_t>(i)] = 0;
      continue;
    }
    for (int k = 0; k < 3; ++k) f.position_mm[3 * i + k] = static_cast<double>(coord(rng));
  }
  if (markers >= 4) {
    f.observed[0] = f.observed[1] = f.observed[2] = f.observed[3] = 1;
    f.position_mm[0] = -0.0;
    f.position_mm[1] = static_cast<double>(std::numeric_limits<float>::denorm_min());
    f.position_mm[2] = 1e6;  // the largest magnitude IngestLimits accepts by default (exact in float)
    f.position_mm[3] = static_cast<double>(-std::numeric_limits<float>::min());
    f.position_mm[4] = static_cast<double>(std::nextafter(1.0f, 2.0f));
    f.position_mm[5] = static_cast<double>(static_cast<float>(0.1));
  }
  if (residuals) {
    f.residual_mm.resize(markers);
    for (int i = 0; i < markers; ++i) f.residual_mm[i] = static_cast<double>(0.25f * float(i % 7));
  }
  return f;
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

Ingest DecodeOk(const std::string& bytes) {
  std::string_view cause;
  Result<Ingest> r = DecodeIngest(bytes.data(), bytes.size(), {}, &cause);
  EXPECT_TRUE(r.ok()) << r.status().ToString() << " cause " << cause;
  return r.ok() ? std::move(r).value() : Ingest{};
}

// Decodes and expects a rejection with `cause`; returns the status message.
std::string ExpectReject(const std::string& bytes, std::string_view expected_cause,
                         const IngestLimits& limits = {}) {
  std::string_view cause = "unset";
  Result<Ingest> r = DecodeIngest(bytes.data(), bytes.size(), limits, &cause);
  EXPECT_FALSE(r.ok()) << "expected rejection with cause " << expected_cause;
  EXPECT_EQ(cause, expected_cause) << r.status().ToString();
  return r.ok() ? std::string() : r.status().message();
}

std::string Serialized(const google::protobuf::MessageLite& m) {
  std::string s;
  EXPECT_TRUE(m.SerializeToString(&s));
  return s;
}

// A wire frame built by hand, for cases the encoder refuses to produce.
mend::v1::IngestMessage WireFrame(int markers, int positions, int residuals) {
  mend::v1::IngestMessage m;
  mend::v1::InputFrame* f = m.mutable_frame();
  f->set_stream_id("s1");
  f->set_epoch(7);
  f->set_sequence(12);
  for (int i = 0; i < markers; ++i) f->add_observed(true);
  for (int i = 0; i < positions; ++i) f->add_position_mm(float(i));
  for (int i = 0; i < residuals; ++i) f->add_residual_mm(0.5f);
  return m;
}

mend::v1::IngestMessage WireDescription(int markers) {
  mend::v1::IngestMessage m;
  mend::v1::StreamDescription* d = m.mutable_description();
  d->set_stream_id("s1");
  for (int i = 0; i < markers; ++i) d->add_labels("L" + std::to_string(i));
  d->set_rate_hz(100.0);
  d->set_units("mm");
  return m;
}

// ---------------------------------------------------------------- round trips

TEST(Codec, DescriptionRoundTrips) {
  StreamInfo info = MakeInfo(41);
  std::string bytes;
  ASSERT_TRUE(EncodeDescription(info, 1234567, &bytes).ok());
  Ingest in = DecodeOk(bytes);
  ASSERT_TRUE(std::holds_alternative<Description>(in));
  const Description& d = std::get<Description>(in);
  EXPECT_EQ(d.epoch, 1234567u);
  EXPECT_EQ(d.units, "mm");
  EXPECT_EQ(d.info.stream_id, info.stream_id);
  EXPECT_EQ(d.info.source, info.source);
  EXPECT_EQ(d.info.labels, info.labels);
  EXPECT_EQ(d.info.rate_hz, 120.0);
  ASSERT_EQ(d.info.skeleton.size(), 2u);
  EXPECT_EQ(d.info.skeleton[0].a, 0);
  EXPECT_EQ(d.info.skeleton[0].b, 1);
  EXPECT_EQ(d.info.skeleton[0].length_mm, 123.5);
  EXPECT_EQ(d.info.skeleton[1].length_mm, 0.0);
}

TEST(Codec, EmptyUnitsMeanMillimetres) {
  std::string bytes;
  ASSERT_TRUE(EncodeDescription(MakeInfo(3), 1, &bytes, "").ok());
  Ingest in = DecodeOk(bytes);
  EXPECT_EQ(std::get<Description>(in).units, "");
}

TEST(Codec, FrameRoundTripsBitForBit) {
  const int markers = 41;
  Frame frame = MakeFrame(markers, 99, 1);
  std::string bytes;
  ASSERT_TRUE(EncodeFrame("85_02", 5, frame, 1'700'000'000'123'456'789, &bytes).ok());
  Ingest in = DecodeOk(bytes);
  ASSERT_TRUE(std::holds_alternative<IngestFrame>(in));
  const IngestFrame& f = std::get<IngestFrame>(in);
  EXPECT_EQ(f.stream_id, "85_02");
  EXPECT_EQ(f.epoch, 5u);
  EXPECT_EQ(f.send_time_ns, 1'700'000'000'123'456'789);
  EXPECT_EQ(f.invalid_values, 0);
  EXPECT_EQ(f.invalid_residuals, 0);
  EXPECT_EQ(f.frame.sequence, 99u);
  EXPECT_EQ(f.frame.capture_time_ns, frame.capture_time_ns);
  EXPECT_EQ(f.frame.observed, frame.observed);
  ASSERT_EQ(f.frame.position_mm.size(), 3 * markers);
  for (int i = 0; i < 3 * markers; ++i) {
    EXPECT_TRUE(SameBits(f.frame.position_mm[i], frame.position_mm[i])) << "value " << i;
  }
  ASSERT_EQ(f.frame.residual_mm.size(), markers);
  for (int i = 0; i < markers; ++i) EXPECT_EQ(f.frame.residual_mm[i], frame.residual_mm[i]);
  // -0.0 kept its sign bit.
  EXPECT_TRUE(std::signbit(f.frame.position_mm[0]));
}

TEST(Codec, FrameWithoutResidualsRoundTrips) {
  Frame frame = MakeFrame(5, 1, 2, /*residuals=*/false);
  std::string bytes;
  ASSERT_TRUE(EncodeFrame("s", 0, frame, 0, &bytes).ok());
  Ingest in = DecodeOk(bytes);
  EXPECT_EQ(std::get<IngestFrame>(in).frame.residual_mm.size(), 0);
}

TEST(Codec, DoublesThatAreNotFloat32AreRoundedOnceAtTheProducer) {
  Frame frame = MakeFrame(3, 1, 3);
  frame.observed = {1, 1, 1};
  frame.position_mm[0] = 0.1;  // not representable in float32
  frame.position_mm[1] = 1234.56789012345;
  std::string bytes;
  ASSERT_TRUE(EncodeFrame("s", 0, frame, 0, &bytes).ok());
  const IngestFrame f = std::get<IngestFrame>(DecodeOk(bytes));
  EXPECT_EQ(f.frame.position_mm[0], static_cast<double>(static_cast<float>(0.1)));
  EXPECT_EQ(f.frame.position_mm[1], static_cast<double>(static_cast<float>(1234.56789012345)));
  // Once float32, re-encoding changes nothing.
  std::string again;
  ASSERT_TRUE(EncodeFrame("s", 0, f.frame, 0, &again).ok());
  EXPECT_EQ(again, bytes);
}

TEST(Codec, MissingMarkersAreSentAsZero) {
  Frame frame = MakeFrame(3, 1, 4);
  frame.observed = {1, 0, 1};
  frame.position_mm.segment<3>(3) << 5.0, 6.0, 7.0;  // value under a missing marker
  std::string bytes;
  ASSERT_TRUE(EncodeFrame("s", 0, frame, 0, &bytes).ok());
  mend::v1::IngestMessage wire;
  ASSERT_TRUE(wire.ParseFromString(bytes));
  EXPECT_EQ(wire.frame().position_mm(3), 0.0f);
  EXPECT_EQ(wire.frame().position_mm(4), 0.0f);
  EXPECT_EQ(wire.frame().position_mm(5), 0.0f);
  EXPECT_FALSE(wire.frame().observed(1));
}

TEST(Codec, EndRoundTrips) {
  std::string bytes;
  ASSERT_TRUE(EncodeEnd("85_02", 9, 809, &bytes).ok());
  const EndOfStream e = std::get<EndOfStream>(DecodeOk(bytes));
  EXPECT_EQ(e.stream_id, "85_02");
  EXPECT_EQ(e.epoch, 9u);
  EXPECT_EQ(e.last_sequence, 809u);
}

RepairedFrame MakeRepaired(const Frame& input) {
  RepairedFrame r;
  r.input = input;
  const int n = input.marker_count();
  r.position_mm = input.position_mm;
  r.state.resize(static_cast<size_t>(n));
  r.error_mm = Eigen::VectorXf::Zero(n);
  for (int i = 0; i < n; ++i) {
    if (input.observed[static_cast<size_t>(i)]) {
      r.state[static_cast<size_t>(i)] = MarkerState::kObserved;
      continue;
    }
    const MarkerState s = i % 3 == 0   ? MarkerState::kFilled
                          : i % 3 == 1 ? MarkerState::kPredicted
                                       : MarkerState::kUnrecoverable;
    r.state[static_cast<size_t>(i)] = s;
    if (s != MarkerState::kUnrecoverable) {
      for (int k = 0; k < 3; ++k) r.position_mm[3 * i + k] = 100.0 * i + k + 1.0 / 3.0;
      r.error_mm[i] = 2.5f + float(i);
    }
  }
  r.deadline_missed = true;
  return r;
}

TEST(Codec, RepairedFrameRoundTripsWithTimings) {
  const int markers = 41;
  Frame input = MakeFrame(markers, 321, 5);
  RepairedFrame repaired = MakeRepaired(input);
  PublishTiming timing{111, 222, 333, 444, 555, 6, 888};
  std::string bytes;
  ASSERT_TRUE(EncodeRepaired("85_02", 3, repaired, 777, timing, &bytes).ok());
  std::string_view cause;
  Result<Publish> r = DecodePublish(bytes.data(), bytes.size(), &cause);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_TRUE(std::holds_alternative<PublishedFrame>(*r));
  const PublishedFrame& p = std::get<PublishedFrame>(*r);
  EXPECT_EQ(p.stream_id, "85_02");
  EXPECT_EQ(p.epoch, 3u);
  EXPECT_EQ(p.send_time_ns, 777);
  EXPECT_EQ(p.timing.receive_time_ns, 111);
  EXPECT_EQ(p.timing.publish_time_ns, 222);
  EXPECT_EQ(p.timing.decode_ns, 333);
  EXPECT_EQ(p.timing.fill_ns, 444);
  EXPECT_EQ(p.timing.encode_ns, 555);
  EXPECT_EQ(p.timing.held_frames, 6u);
  EXPECT_EQ(p.timing.release_receive_time_ns, 888);
  EXPECT_TRUE(p.frame.deadline_missed);
  EXPECT_EQ(p.frame.input.sequence, 321u);
  EXPECT_EQ(p.frame.input.capture_time_ns, input.capture_time_ns);
  EXPECT_EQ(p.frame.state, repaired.state);
  EXPECT_EQ(p.frame.input.observed, input.observed);
  for (int i = 0; i < markers; ++i) {
    const MarkerState s = repaired.state[static_cast<size_t>(i)];
    for (int k = 0; k < 3; ++k) {
      const double got = p.frame.position_mm[3 * i + k];
      if (s == MarkerState::kObserved) {
        EXPECT_TRUE(SameBits(got, input.position_mm[3 * i + k])) << "marker " << i;
        EXPECT_TRUE(SameBits(p.frame.input.position_mm[3 * i + k], input.position_mm[3 * i + k]));
      } else if (s == MarkerState::kUnrecoverable) {
        EXPECT_EQ(got, 0.0);
      } else {
        // Filled values are rounded to float32 once.
        EXPECT_EQ(got, double(float(repaired.position_mm[3 * i + k])));
      }
    }
    EXPECT_EQ(p.frame.error_mm[i], repaired.error_mm[i]);
  }
  ASSERT_EQ(p.frame.input.residual_mm.size(), markers);
  for (int i = 0; i < markers; ++i) EXPECT_EQ(p.frame.input.residual_mm[i], input.residual_mm[i]);
}

TEST(Codec, ObservedPositionsSurviveProducerToSubscriberBitForBit) {
  // producer -> (wire) -> mendd decode -> repaired -> (wire) -> subscriber decode.
  const int markers = 41;
  IngestEncoder producer;
  IngestDecoder daemon_in;
  PublishEncoder daemon_out;
  PublishDecoder subscriber;
  std::string wire_in, wire_out;
  Ingest ingest;
  Publish publish;
  for (uint64_t seq = 0; seq < 50; ++seq) {
    const Frame sent = MakeFrame(markers, seq, 100 + static_cast<uint32_t>(seq));
    ASSERT_TRUE(producer.EncodeFrame("85_02", 1, sent, 0, &wire_in).ok());
    ASSERT_TRUE(daemon_in.DecodeInto(wire_in.data(), wire_in.size(), &ingest).ok());
    const RepairedFrame repaired = MakeRepaired(std::get<IngestFrame>(ingest).frame);
    ASSERT_TRUE(daemon_out.EncodeRepaired("85_02", 1, repaired, 0, {}, &wire_out).ok());
    ASSERT_TRUE(subscriber.DecodeInto(wire_out.data(), wire_out.size(), &publish).ok());
    const PublishedFrame& got = std::get<PublishedFrame>(publish);
    for (int i = 0; i < markers; ++i) {
      if (!sent.observed[static_cast<size_t>(i)]) continue;
      ASSERT_EQ(got.frame.state[static_cast<size_t>(i)], MarkerState::kObserved);
      for (int k = 0; k < 3; ++k) {
        ASSERT_TRUE(SameBits(got.frame.position_mm[3 * i + k], sent.position_mm[3 * i + k]))
            << "sequence " << seq << " marker " << i;
      }
    }
  }
}

TEST(Codec, PublishedDescriptionAndStreamEndedRoundTrip) {
  std::string bytes;
  ASSERT_TRUE(EncodePublishedDescription(MakeInfo(4, "a"), 17, &bytes).ok());
  Result<Publish> d = DecodePublish(bytes.data(), bytes.size());
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_EQ(std::get<Description>(*d).info.labels.size(), 4u);
  EXPECT_EQ(std::get<Description>(*d).epoch, 17u);

  StreamEnded ended{"a", 17, 810, "end of stream"};
  ASSERT_TRUE(EncodeStreamEnded(ended, &bytes).ok());
  Result<Publish> e = DecodePublish(bytes.data(), bytes.size());
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  const StreamEnded& got = std::get<StreamEnded>(*e);
  EXPECT_EQ(got.stream_id, "a");
  EXPECT_EQ(got.epoch, 17u);
  EXPECT_EQ(got.frames_published, 810u);
  EXPECT_EQ(got.reason, "end of stream");
}

TEST(Codec, ControlMessagesRoundTrip) {
  std::string bytes;
  ASSERT_TRUE(EncodeStatusRequest("85_02", &bytes, "tok").ok());
  Result<mend::v1::ControlRequest> req = DecodeControlRequest(bytes.data(), bytes.size());
  ASSERT_TRUE(req.ok());
  EXPECT_EQ(req->status().stream_id(), "85_02");
  EXPECT_EQ(req->token(), "tok");

  ASSERT_TRUE(EncodeResetRequest("85_02", &bytes).ok());
  req = DecodeControlRequest(bytes.data(), bytes.size());
  ASSERT_TRUE(req.ok());
  EXPECT_EQ(req->reset().stream_id(), "85_02");
  EXPECT_FALSE(EncodeResetRequest("", &bytes).ok());

  mend::v1::ControlReply reply;
  reply.set_ok(true);
  reply.mutable_status()->set_version("0.1.0");
  reply.mutable_status()->add_streams()->set_stream_id("85_02");
  ASSERT_TRUE(EncodeControlReply(reply, &bytes).ok());
  Result<mend::v1::ControlReply> got = DecodeControlReply(bytes.data(), bytes.size());
  ASSERT_TRUE(got.ok());
  EXPECT_TRUE(got->ok());
  EXPECT_EQ(got->status().streams(0).stream_id(), "85_02");

  EXPECT_EQ(DecodeControlRequest("", 0).status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(DecodeControlReply("\xff\xff", 2).status().code(), StatusCode::kCorrupt);
}

TEST(Codec, DecoderReusesOutputAcrossMessageTypes) {
  IngestDecoder decoder;
  Ingest out;
  std::string desc, frame, end;
  ASSERT_TRUE(EncodeDescription(MakeInfo(3), 1, &desc).ok());
  ASSERT_TRUE(EncodeFrame("85_02", 1, MakeFrame(3, 0, 9), 0, &frame).ok());
  ASSERT_TRUE(EncodeEnd("85_02", 1, 0, &end).ok());
  for (int round = 0; round < 3; ++round) {
    ASSERT_TRUE(decoder.DecodeInto(desc.data(), desc.size(), &out).ok());
    EXPECT_TRUE(std::holds_alternative<Description>(out));
    ASSERT_TRUE(decoder.DecodeInto(frame.data(), frame.size(), &out).ok());
    EXPECT_EQ(std::get<IngestFrame>(out).frame.marker_count(), 3);
    ASSERT_TRUE(decoder.DecodeInto(end.data(), end.size(), &out).ok());
    EXPECT_TRUE(std::holds_alternative<EndOfStream>(out));
  }
}

// ----------------------------------------------------------- NaN and infinity

TEST(Codec, NonFiniteCoordinatesBecomeMissingAndAreCounted) {
  Frame frame = MakeFrame(6, 4, 6);
  frame.observed = {1, 1, 1, 1, 0, 1};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  frame.position_mm[0] = nan;       // marker 0: x NaN
  frame.position_mm[4] = inf;       // marker 1: y +inf
  frame.position_mm[8] = -inf;      // marker 2: z -inf
  frame.position_mm[12] = nan;      // marker 4 is not observed: ignored, not counted
  frame.residual_mm[5] = nan;       // residual of an observed, finite marker
  std::string bytes;
  ASSERT_TRUE(EncodeFrame("s", 0, frame, 0, &bytes).ok());  // NaN travels as NaN
  const IngestFrame f = std::get<IngestFrame>(DecodeOk(bytes));
  EXPECT_EQ(f.invalid_values, 3);
  EXPECT_EQ(f.invalid_residuals, 1);
  EXPECT_EQ(f.frame.observed, (std::vector<uint8_t>{0, 0, 0, 1, 0, 1}));
  for (int i = 0; i < 9; ++i) EXPECT_EQ(f.frame.position_mm[i], 0.0) << i;
  for (int i = 0; i < 18; ++i) EXPECT_TRUE(std::isfinite(f.frame.position_mm[i])) << i;
  EXPECT_EQ(f.frame.residual_mm[5], 0.0);
  EXPECT_TRUE(SameBits(f.frame.position_mm[9], frame.position_mm[9]));
}

TEST(Codec, AbsurdCoordinatesBecomeMissingAndAreCounted) {
  Frame frame = MakeFrame(5, 2, 5);
  frame.observed = {1, 1, 1, 1, 1};
  frame.position_mm[0] = 1e30;                               // far beyond float's usual range
  frame.position_mm[4] = -2e6;                               // 2 km
  frame.position_mm[8] = std::numeric_limits<float>::max();  // the largest float
  frame.position_mm[9] = 1e6;                                // exactly the limit: kept
  std::string bytes;
  ASSERT_TRUE(EncodeFrame("s", 0, frame, 0, &bytes).ok());
  const IngestFrame f = std::get<IngestFrame>(DecodeOk(bytes));
  EXPECT_EQ(f.invalid_values, 3);
  EXPECT_EQ(f.frame.observed, (std::vector<uint8_t>{0, 0, 0, 1, 1}));
  for (int i = 0; i < 9; ++i) EXPECT_EQ(f.frame.position_mm[i], 0.0) << i;
  EXPECT_EQ(f.frame.position_mm[9], 1e6);
  EXPECT_TRUE(SameBits(f.frame.position_mm[12], frame.position_mm[12]));

  // The limit is a setting: a wider one keeps the 2 km value.
  IngestLimits wide;
  wide.max_abs_position_mm = 1e7;
  auto decoded = DecodeIngest(bytes.data(), bytes.size(), wide);
  ASSERT_TRUE(decoded.ok());
  EXPECT_EQ(std::get<IngestFrame>(*decoded).invalid_values, 2);
  EXPECT_EQ(std::get<IngestFrame>(*decoded).frame.observed[1], 1);
}

// ------------------------------------------------------------------ rejections

TEST(CodecReject, EmptyBufferHasNoBody) {
  std::string msg = ExpectReject("", reject::kEmptyMessage);
  EXPECT_NE(msg.find("no body"), std::string::npos) << msg;
  std::string_view cause;
  EXPECT_FALSE(DecodeIngest(nullptr, 0, {}, &cause).ok());
  EXPECT_EQ(cause, reject::kEmptyMessage);
}

TEST(CodecReject, GarbageBytesAreMalformed) {
  EXPECT_EQ(DecodeIngest("\xff\xff\xff\xff", 4).status().code(), StatusCode::kCorrupt);
  ExpectReject(std::string("\xff\xff\xff\xff", 4), reject::kMalformed);
  ExpectReject("hello, mendd", reject::kMalformed);
}

TEST(CodecReject, RandomBytesNeverCrashAndAlwaysNameACause) {
  std::mt19937 rng(42);
  int accepted = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    std::string bytes(rng() % 64, '\0');
    for (char& c : bytes) c = static_cast<char>(rng());
    std::string_view cause;
    Result<Ingest> r = DecodeIngest(bytes.data(), bytes.size(), {}, &cause);
    if (r.ok()) {
      ++accepted;
      continue;
    }
    bool known = false;
    for (std::string_view c : reject::kIngestCauses) known |= c == cause;
    EXPECT_TRUE(known) << "cause '" << cause << "' for " << r.status().ToString();
    EXPECT_FALSE(r.status().message().empty());
  }
  // Random bytes essentially never form a valid description or frame.
  EXPECT_LT(accepted, 5);
}

TEST(CodecReject, EveryTruncationOfAFrameIsMalformed) {
  std::string bytes;
  ASSERT_TRUE(EncodeFrame("85_02", 1, MakeFrame(41, 3, 7), 5, &bytes).ok());
  for (size_t n = 1; n < bytes.size(); ++n) {
    std::string_view cause;
    Result<Ingest> r = DecodeIngest(bytes.data(), n, {}, &cause);
    ASSERT_FALSE(r.ok()) << "prefix of " << n << " of " << bytes.size() << " bytes decoded";
    EXPECT_EQ(cause, reject::kMalformed) << n;
  }
}

TEST(CodecReject, ControlRequestOnTheIngestPath) {
  // Protobuf bytes carry no type: a ControlRequest's field 1 (status) lines up
  // with IngestMessage field 1 (description), so it reads as a description
  // without labels; its field 2 (reset) reads as a frame without markers.
  mend::v1::ControlRequest status;
  status.mutable_status()->set_stream_id("85_02");
  std::string msg = ExpectReject(Serialized(status), reject::kNoLabels);
  EXPECT_NE(msg.find("85_02"), std::string::npos);

  mend::v1::ControlRequest all;
  all.mutable_status();  // stream_id "" = all streams
  ExpectReject(Serialized(all), reject::kEmptyStreamId);

  mend::v1::ControlRequest reset;
  reset.mutable_reset()->set_stream_id("85_02");
  ExpectReject(Serialized(reset), reject::kObservedCount);

  // The token (field 3, a string) lands on EndOfStream (field 3, a message):
  // "abc" does not parse as one.
  mend::v1::ControlRequest token;
  token.set_token("abc");
  ExpectReject(Serialized(token), reject::kMalformed);
}

TEST(CodecReject, PublishMessageOnTheIngestPath) {
  // A RepairedFrame (PublishMessage field 1) lines up with description: its
  // fields of other wire types become unknown fields, but its packed floats
  // (field 5) are read as a Bone message (description field 5) and do not parse.
  std::string bytes;
  ASSERT_TRUE(EncodeRepaired("85_02", 1, MakeRepaired(MakeFrame(4, 0, 8)), 0, {}, &bytes).ok());
  ExpectReject(bytes, reject::kMalformed);
}

TEST(CodecReject, StreamIds) {
  mend::v1::IngestMessage m = WireFrame(2, 6, 0);
  m.mutable_frame()->set_stream_id("");
  ExpectReject(Serialized(m), reject::kEmptyStreamId);
  m.mutable_frame()->set_stream_id(std::string(64, 'x'));
  EXPECT_TRUE(DecodeIngest(Serialized(m).data(), Serialized(m).size()).ok());
  m.mutable_frame()->set_stream_id(std::string(65, 'x'));
  std::string msg = ExpectReject(Serialized(m), reject::kLongStreamId);
  EXPECT_NE(msg.find("65 bytes"), std::string::npos) << msg;

  mend::v1::IngestMessage d = WireDescription(2);
  d.mutable_description()->clear_stream_id();
  ExpectReject(Serialized(d), reject::kEmptyStreamId);
  mend::v1::IngestMessage e;
  e.mutable_end()->set_epoch(1);
  ExpectReject(Serialized(e), reject::kEmptyStreamId);
}

TEST(CodecReject, DescriptionWithoutLabels) {
  std::string msg = ExpectReject(Serialized(WireDescription(0)), reject::kNoLabels);
  EXPECT_NE(msg.find("no labels"), std::string::npos) << msg;
  std::string bytes;
  EXPECT_FALSE(EncodeDescription(MakeInfo(0), 0, &bytes).ok());
}

TEST(CodecReject, DescriptionRates) {
  for (double rate : {0.0, -120.0, std::numeric_limits<double>::quiet_NaN(),
                      std::numeric_limits<double>::infinity()}) {
    mend::v1::IngestMessage m = WireDescription(3);
    m.mutable_description()->set_rate_hz(rate);
    ExpectReject(Serialized(m), reject::kBadRate);
  }
  mend::v1::IngestMessage m = WireDescription(3);
  m.mutable_description()->clear_rate_hz();
  ExpectReject(Serialized(m), reject::kBadRate);
}

TEST(CodecReject, DescriptionUnits) {
  for (const char* units : {"m", "cm", "MM", "mm "}) {
    mend::v1::IngestMessage m = WireDescription(3);
    m.mutable_description()->set_units(units);
    std::string msg = ExpectReject(Serialized(m), reject::kBadUnits);
    EXPECT_NE(msg.find("millimetres"), std::string::npos) << msg;
  }
  std::string bytes;
  EXPECT_FALSE(EncodeDescription(MakeInfo(3), 0, &bytes, "m").ok());
}

TEST(CodecReject, DescriptionSkeleton) {
  auto with_bone = [](uint32_t a, uint32_t b, double length) {
    mend::v1::IngestMessage m = WireDescription(3);
    mend::v1::Bone* bone = m.mutable_description()->add_skeleton();
    bone->set_marker_a(a);
    bone->set_marker_b(b);
    bone->set_length_mm(length);
    return Serialized(m);
  };
  EXPECT_TRUE(std::holds_alternative<Description>(DecodeOk(with_bone(0, 2, 10.0))));
  std::string msg = ExpectReject(with_bone(0, 3, 10.0), reject::kBadSkeleton);
  EXPECT_NE(msg.find("3 labels"), std::string::npos) << msg;
  ExpectReject(with_bone(0xffffffffu, 1, 10.0), reject::kBadSkeleton);
  ExpectReject(with_bone(1, 1, 10.0), reject::kBadSkeleton);
  ExpectReject(with_bone(0, 1, -1.0), reject::kBadSkeleton);
  ExpectReject(with_bone(0, 1, std::numeric_limits<double>::quiet_NaN()), reject::kBadSkeleton);
}

TEST(CodecReject, DescriptionDuplicateLabels) {
  mend::v1::IngestMessage m = WireDescription(3);
  m.mutable_description()->set_labels(2, "L0");
  std::string msg = ExpectReject(Serialized(m), reject::kDuplicateLabel);
  EXPECT_NE(msg.find("'L0'"), std::string::npos) << msg;
}

TEST(CodecReject, Oversized) {
  IngestLimits limits;
  limits.max_markers = 10;
  ExpectReject(Serialized(WireDescription(11)), reject::kOversized, limits);
  ExpectReject(Serialized(WireFrame(11, 33, 0)), reject::kOversized, limits);
  limits = {};
  limits.max_message_bytes = 100;
  ExpectReject(Serialized(WireFrame(20, 60, 0)), reject::kOversized, limits);
  limits = {};
  limits.max_label_bytes = 4;
  mend::v1::IngestMessage m = WireDescription(2);
  m.mutable_description()->set_labels(0, "LongLabel");
  ExpectReject(Serialized(m), reject::kOversized, limits);
  EXPECT_EQ(DecodeIngest(Serialized(m).data(), Serialized(m).size(), limits).status().code(),
            StatusCode::kOutOfRange);
}

TEST(CodecReject, FramePositionCountDisagreesWithObserved) {
  std::string msg = ExpectReject(Serialized(WireFrame(41, 122, 0)), reject::kPositionCount);
  EXPECT_NE(msg.find("122 position_mm values for 41 observed entries"), std::string::npos) << msg;
  EXPECT_NE(msg.find("3 x 41 = 123"), std::string::npos) << msg;
  ExpectReject(Serialized(WireFrame(41, 124, 0)), reject::kPositionCount);
  ExpectReject(Serialized(WireFrame(41, 0, 0)), reject::kPositionCount);
}

TEST(CodecReject, FrameWithoutObservedEntries) {
  std::string msg = ExpectReject(Serialized(WireFrame(0, 123, 0)), reject::kObservedCount);
  EXPECT_NE(msg.find("observed"), std::string::npos) << msg;
}

TEST(CodecReject, FrameResidualCount) {
  EXPECT_TRUE(std::holds_alternative<IngestFrame>(DecodeOk(Serialized(WireFrame(4, 12, 4)))));
  EXPECT_TRUE(std::holds_alternative<IngestFrame>(DecodeOk(Serialized(WireFrame(4, 12, 0)))));
  ExpectReject(Serialized(WireFrame(4, 12, 3)), reject::kResidualCount);
  ExpectReject(Serialized(WireFrame(4, 12, 5)), reject::kResidualCount);
}

TEST(CodecReject, EncoderRefusesInconsistentFrames) {
  Frame frame = MakeFrame(4, 0, 10);
  std::string bytes;
  frame.position_mm.resize(11);
  EXPECT_EQ(EncodeFrame("s", 0, frame, 0, &bytes).code(), StatusCode::kInvalidArgument);
  frame = MakeFrame(4, 0, 10);
  frame.residual_mm.resize(2);
  EXPECT_FALSE(EncodeFrame("s", 0, frame, 0, &bytes).ok());
  EXPECT_FALSE(EncodeFrame("", 0, MakeFrame(4, 0, 10), 0, &bytes).ok());
  EXPECT_FALSE(EncodeFrame("s", 0, Frame{}, 0, &bytes).ok());
}

TEST(CheckFrameAgainst, AcceptsMatchingFrameAndNamesEachMismatch) {
  StreamInfo info = MakeInfo(41);
  std::string_view cause;
  EXPECT_TRUE(CheckFrameAgainst(info, MakeFrame(41, 0, 11), &cause).ok());
  EXPECT_TRUE(CheckFrameAgainst(info, MakeFrame(41, 0, 11, false), &cause).ok());

  Status s = CheckFrameAgainst(info, MakeFrame(40, 5, 11), &cause);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(cause, reject::kMarkerCount);
  EXPECT_NE(s.message().find("40 markers"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("41 labels"), std::string::npos) << s.message();

  Frame f = MakeFrame(41, 0, 11);
  f.position_mm.resize(120);
  EXPECT_FALSE(CheckFrameAgainst(info, f, &cause).ok());
  EXPECT_EQ(cause, reject::kPositionCount);

  f = MakeFrame(41, 0, 11);
  f.residual_mm.resize(40);
  EXPECT_FALSE(CheckFrameAgainst(info, f, &cause).ok());
  EXPECT_EQ(cause, reject::kResidualCount);
}

TEST(PublishReject, CountsAndStates) {
  auto decode = [](const mend::v1::PublishMessage& m) {
    std::string bytes = Serialized(m);
    std::string_view cause = "unset";
    Result<Publish> r = DecodePublish(bytes.data(), bytes.size(), &cause);
    EXPECT_FALSE(r.ok());
    return std::string(cause);
  };
  auto good = [] {
    mend::v1::PublishMessage m;
    mend::v1::RepairedFrame* f = m.mutable_frame();
    f->set_stream_id("s");
    for (int i = 0; i < 2; ++i) f->add_state(mend::v1::MARKER_STATE_FILLED);
    for (int i = 0; i < 6; ++i) f->add_position_mm(1.0f);
    return m;
  };
  {
    std::string bytes = Serialized(good());
    ASSERT_TRUE(DecodePublish(bytes.data(), bytes.size()).ok());
  }
  mend::v1::PublishMessage m = good();
  m.mutable_frame()->add_position_mm(1.0f);
  EXPECT_EQ(decode(m), reject::kPositionCount);
  m = good();
  m.mutable_frame()->add_error_mm(1.0f);
  EXPECT_EQ(decode(m), reject::kErrorCount);
  m = good();
  m.mutable_frame()->add_residual_mm(1.0f);
  EXPECT_EQ(decode(m), reject::kResidualCount);
  m = good();
  m.mutable_frame()->set_state(1, static_cast<mend::v1::MarkerState>(7));
  EXPECT_EQ(decode(m), reject::kBadState);
  m = good();
  m.mutable_frame()->clear_state();
  m.mutable_frame()->clear_position_mm();
  EXPECT_EQ(decode(m), reject::kStateCount);
  m = good();
  m.mutable_frame()->clear_stream_id();
  EXPECT_EQ(decode(m), reject::kEmptyStreamId);
  EXPECT_EQ(decode(mend::v1::PublishMessage{}), reject::kEmptyMessage);

  std::string_view cause;
  EXPECT_FALSE(DecodePublish("\xff\xff", 2, &cause).ok());
  EXPECT_EQ(cause, reject::kMalformed);
}

TEST(IngestLimits, ValidateNamesTheBadField) {
  IngestLimits limits;
  EXPECT_TRUE(limits.Validate().ok());
  limits.max_markers = 0;
  EXPECT_NE(limits.Validate().message().find("max_markers"), std::string::npos);
  limits = {};
  limits.max_message_bytes = 0;
  EXPECT_NE(limits.Validate().message().find("max_message_bytes"), std::string::npos);
  limits = {};
  limits.max_abs_position_mm = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(limits.Validate().message().find("max_abs_position_mm"), std::string::npos);
}

// --------------------------------------------------------------- allocations

TEST(Codec, SteadyStateFramesDoNotAllocate) {
  const int markers = 41;
  IngestEncoder producer;
  IngestDecoder daemon_in;
  PublishEncoder daemon_out;
  PublishDecoder subscriber;
  std::string wire_in, wire_out;
  Ingest ingest;
  Publish publish;
  const Frame sent = MakeFrame(markers, 0, 12);
  const RepairedFrame repaired = MakeRepaired(sent);
  auto round = [&] {
    ASSERT_TRUE(producer.EncodeFrame("85_02", 1, sent, 0, &wire_in).ok());
    ASSERT_TRUE(daemon_in.DecodeInto(wire_in.data(), wire_in.size(), &ingest).ok());
    ASSERT_TRUE(daemon_out.EncodeRepaired("85_02", 1, repaired, 0, {}, &wire_out).ok());
    ASSERT_TRUE(subscriber.DecodeInto(wire_out.data(), wire_out.size(), &publish).ok());
  };
  for (int i = 0; i < 3; ++i) round();  // warm up: capacities grow once
  g_allocations = 0;
  g_count_allocations = true;
  for (int i = 0; i < 100; ++i) round();
  g_count_allocations = false;
  EXPECT_EQ(g_allocations.load(), 0);
}

}  // namespace
}  // namespace mend::proto
