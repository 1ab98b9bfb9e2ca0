// Client transport over real sockets on tcp://127.0.0.1 ephemeral ports. The
// other side of each link is raw ZeroMQ bound in the test (no daemon needed):
// PULL for the producer, (X)PUB for the subscriber, REP for the control client.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <zmq.hpp>

#include "client/control_client.h"
#include "client/curve_keys.h"
#include "client/producer.h"
#include "client/subscriber.h"
#include "proto/codec.h"

namespace mend::client {
namespace {

using namespace std::chrono_literals;
using streaming::Frame;
using streaming::MarkerState;
using streaming::RepairedFrame;
using streaming::StreamInfo;

// Generous: waits end as soon as the message is there; this only bounds a failure.
constexpr auto kPatience = 10s;

std::string BindEphemeral(zmq::socket_t& socket) {
  socket.bind("tcp://127.0.0.1:*");
  return socket.get(zmq::sockopt::last_endpoint);
}

// An endpoint nobody listens on (bound once to get a free port, then closed).
std::string DeadEndpoint() {
  zmq::context_t context;
  zmq::socket_t s(context, zmq::socket_type::pull);
  std::string endpoint = BindEphemeral(s);
  s.close();
  return endpoint;
}

bool WaitReadable(zmq::socket_t& socket, std::chrono::milliseconds timeout) {
  zmq_pollitem_t item{socket.handle(), 0, ZMQ_POLLIN, 0};
  return zmq_poll(&item, 1, static_cast<long>(timeout.count())) > 0;
}

std::string RecvString(zmq::socket_t& socket) {
  if (!WaitReadable(socket, kPatience)) return "<timeout>";
  zmq::message_t m;
  if (!socket.recv(m, zmq::recv_flags::dontwait)) return "<eagain>";
  return m.to_string();
}

StreamInfo MakeInfo(const std::string& id, int markers) {
  StreamInfo info;
  info.stream_id = id;
  info.source = "transport test";
  for (int i = 0; i < markers; ++i) info.labels.push_back("M" + std::to_string(i));
  info.rate_hz = 120.0;
  return info;
}

// Float32 positions (what a capture system sends) with gaps, seeded.
Frame MakeFrame(int markers, uint64_t sequence, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coord(-2000.0f, 2000.0f);
  Frame f;
  f.sequence = sequence;
  f.capture_time_ns = static_cast<int64_t>(sequence) * 8'333'333;
  f.position_mm = Eigen::VectorXd::Zero(3 * markers);
  f.observed.assign(static_cast<size_t>(markers), 1);
  for (int i = 0; i < markers; ++i) {
    if (rng() % 4 == 0) {
      f.observed[static_cast<size_t>(i)] = 0;
      continue;
    }
    for (int k = 0; k < 3; ++k) f.position_mm[3 * i + k] = double(coord(rng));
  }
  return f;
}

RepairedFrame Repair(const Frame& input) {
  RepairedFrame r;
  r.input = input;
  r.position_mm = input.position_mm;
  const int n = input.marker_count();
  r.error_mm = Eigen::VectorXf::Zero(n);
  for (int i = 0; i < n; ++i) {
    const bool seen = input.observed[static_cast<size_t>(i)] != 0;
    r.state.push_back(seen ? MarkerState::kObserved : MarkerState::kPredicted);
    if (!seen) {
      r.position_mm.segment<3>(3 * i) << 1.0 * i, 2.0 * i, 3.0 * i;
      r.error_mm[i] = 4.0f;
    }
  }
  return r;
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// ---------------------------------------------------------------- producer

TEST(Producer, SendsDescriptionFramesAndEndBitExact) {
  zmq::context_t context;
  zmq::socket_t pull(context, zmq::socket_type::pull);
  const std::string endpoint = BindEphemeral(pull);

  Result<Producer> producer = Producer::Connect(endpoint);
  ASSERT_TRUE(producer.ok()) << producer.status().ToString();
  const StreamInfo info = MakeInfo("85_02", 41);
  SendResult sent = producer->SendDescription(info, 77);
  ASSERT_TRUE(sent.ok()) << sent.status().ToString();
  ASSERT_TRUE(sent->has_value());
  EXPECT_GT(**sent, 41u * 4);

  std::vector<Frame> frames;
  for (uint64_t s = 0; s < 30; ++s) {
    frames.push_back(MakeFrame(41, 1000 + s, static_cast<uint32_t>(s)));
    SendResult r = producer->SendFrame("85_02", 77, frames.back());
    ASSERT_TRUE(r.ok() && r->has_value()) << (r.ok() ? "would block" : r.status().ToString());
  }
  ASSERT_TRUE(producer->SendEnd("85_02", 77, 1029).ok());

  proto::IngestDecoder decoder;
  proto::Ingest in;
  std::string bytes = RecvString(pull);
  ASSERT_TRUE(decoder.DecodeInto(bytes.data(), bytes.size(), &in).ok());
  const auto& d = std::get<proto::Description>(in);
  EXPECT_EQ(d.info.labels, info.labels);
  EXPECT_EQ(d.epoch, 77u);

  int64_t previous_send_ns = 0;
  for (const Frame& expected : frames) {
    bytes = RecvString(pull);
    std::string_view cause;
    ASSERT_TRUE(decoder.DecodeInto(bytes.data(), bytes.size(), &in, &cause).ok()) << cause;
    const auto& f = std::get<proto::IngestFrame>(in);
    EXPECT_EQ(f.stream_id, "85_02");
    EXPECT_EQ(f.epoch, 77u);
    EXPECT_EQ(f.frame.sequence, expected.sequence);
    EXPECT_EQ(f.frame.observed, expected.observed);
    for (int i = 0; i < expected.position_mm.size(); ++i) {
      ASSERT_TRUE(SameBits(f.frame.position_mm[i], expected.position_mm[i])) << i;
    }
    EXPECT_GT(f.send_time_ns, 0);
    EXPECT_GE(f.send_time_ns, previous_send_ns);
    previous_send_ns = f.send_time_ns;
  }
  EXPECT_EQ(previous_send_ns, producer->last_send_time_ns());

  bytes = RecvString(pull);
  ASSERT_TRUE(decoder.DecodeInto(bytes.data(), bytes.size(), &in).ok());
  EXPECT_EQ(std::get<proto::EndOfStream>(in).last_sequence, 1029u);
}

TEST(Producer, RefusesBadMessagesBeforeTheyLeave) {
  zmq::context_t context;
  zmq::socket_t pull(context, zmq::socket_type::pull);
  Result<Producer> producer = Producer::Connect(BindEphemeral(pull));
  ASSERT_TRUE(producer.ok());

  StreamInfo bad = MakeInfo("s", 3);
  bad.rate_hz = 0;
  SendResult r = producer->SendDescription(bad, 1);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("rate_hz"), std::string::npos);

  Frame frame = MakeFrame(3, 0, 1);
  frame.position_mm.resize(8);
  r = producer->SendFrame("s", 1, frame);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("position_mm"), std::string::npos);

  // Then a good one: the first thing the peer sees.
  ASSERT_TRUE(producer->SendEnd("s", 1, 0).ok());
  std::string bytes = RecvString(pull);
  Result<proto::Ingest> in = proto::DecodeIngest(bytes.data(), bytes.size());
  ASSERT_TRUE(in.ok());
  EXPECT_TRUE(std::holds_alternative<proto::EndOfStream>(*in));
}

TEST(Producer, SendRawDeliversArbitraryBytes) {
  zmq::context_t context;
  zmq::socket_t pull(context, zmq::socket_type::pull);
  Result<Producer> producer = Producer::Connect(BindEphemeral(pull));
  ASSERT_TRUE(producer.ok());
  ASSERT_TRUE(producer->SendRaw("\xff\xfe", 2).ok());
  EXPECT_EQ(RecvString(pull), "\xff\xfe");
}

TEST(Producer, WouldBlockIsAnEmptyResultNotAnError) {
  ProducerOptions options;
  options.immediate = true;  // no connection, no queue: every send would block
  options.send_timeout_ms = 20;
  options.linger_ms = 0;
  Result<Producer> producer = Producer::Connect(DeadEndpoint(), options);
  ASSERT_TRUE(producer.ok()) << producer.status().ToString();
  SendResult r = producer->SendFrame("s", 1, MakeFrame(3, 0, 2), SendMode::kDontWait);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->has_value());
  r = producer->SendFrame("s", 1, MakeFrame(3, 1, 2), SendMode::kBlock);  // waits 20 ms
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_FALSE(r->has_value());
  EXPECT_EQ(producer->last_send_time_ns(), 0);
}

TEST(Producer, QueuesUpToTheHighWaterMarkWhileTheDaemonIsDown) {
  ProducerOptions options;
  options.send_high_water_mark = 4;
  options.linger_ms = 0;
  Result<Producer> producer = Producer::Connect(DeadEndpoint(), options);
  ASSERT_TRUE(producer.ok());
  int queued = 0;
  for (int i = 0; i < 100; ++i) {
    SendResult r = producer->SendFrame("s", 1, MakeFrame(3, uint64_t(i), 3), SendMode::kDontWait);
    ASSERT_TRUE(r.ok());
    if (!r->has_value()) break;
    ++queued;
  }
  EXPECT_GE(queued, 1);
  EXPECT_LT(queued, 100);
}

TEST(Producer, BadEndpointsAndOptionsAreInvalidArgument) {
  Result<Producer> p = Producer::Connect("tcp://");
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().code(), StatusCode::kInvalidArgument) << p.status().ToString();
  p = Producer::Connect("bogus://127.0.0.1:1");
  ASSERT_FALSE(p.ok());
  EXPECT_EQ(p.status().code(), StatusCode::kInvalidArgument) << p.status().ToString();

  ProducerOptions options;
  options.send_high_water_mark = 0;
  p = Producer::Connect("tcp://127.0.0.1:1", options);
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("send_high_water_mark"), std::string::npos);
  options = {};
  options.curve.server_public_key = "short";
  EXPECT_NE(options.Validate().message().find("server_public_key"), std::string::npos);
}

TEST(Producer, MovedProducerKeepsWorking) {
  zmq::context_t context;
  zmq::socket_t pull(context, zmq::socket_type::pull);
  const std::string endpoint = BindEphemeral(pull);
  Result<Producer> first = Producer::Connect(endpoint);
  ASSERT_TRUE(first.ok());
  Producer producer = std::move(first).value();
  Result<Producer> other = Producer::Connect(DeadEndpoint());
  ASSERT_TRUE(other.ok());
  producer = std::move(other).value();  // replaces (and closes) the first
  producer = Producer::Connect(endpoint).value();
  ASSERT_TRUE(producer.SendEnd("s", 1, 2).ok());
  EXPECT_FALSE(RecvString(pull).empty());
}

TEST(Producer, CurveEncryptedLinkDelivers) {
  Result<CurveKeyPair> server = GenerateCurveKeyPair();
  Result<CurveKeyPair> client = GenerateCurveKeyPair();
  if (!server.ok()) GTEST_SKIP() << server.status().ToString();
  ASSERT_TRUE(client.ok());
  zmq::context_t context;
  zmq::socket_t pull(context, zmq::socket_type::pull);
  pull.set(zmq::sockopt::curve_server, true);
  pull.set(zmq::sockopt::curve_secretkey, server->secret_key);
  const std::string endpoint = BindEphemeral(pull);

  ProducerOptions options;
  options.curve = {server->public_key, client->public_key, client->secret_key};
  Result<Producer> producer = Producer::Connect(endpoint, options);
  ASSERT_TRUE(producer.ok()) << producer.status().ToString();
  const Frame frame = MakeFrame(5, 9, 4);
  ASSERT_TRUE(producer->SendFrame("secure", 1, frame).ok());
  std::string bytes = RecvString(pull);
  Result<proto::Ingest> in = proto::DecodeIngest(bytes.data(), bytes.size());
  ASSERT_TRUE(in.ok()) << in.status().ToString() << " (" << bytes << ")";
  EXPECT_EQ(std::get<proto::IngestFrame>(*in).frame.sequence, 9u);
}

// -------------------------------------------------------------- subscriber

// An XPUB socket: a PUB that also tells the test when a subscription arrived,
// so nothing is published before the subscriber can receive it.
struct Publisher {
  zmq::context_t context;
  zmq::socket_t socket{context, zmq::socket_type::xpub};
  std::string endpoint = BindEphemeral(socket);

  // Waits for a subscription to `topic`.
  bool AwaitSubscription(const std::string& topic) {
    while (WaitReadable(socket, kPatience)) {
      zmq::message_t m;
      if (!socket.recv(m, zmq::recv_flags::dontwait)) continue;
      const std::string s = m.to_string();
      if (!s.empty() && s[0] == 1 && s.substr(1) == topic) return true;
    }
    return false;
  }
  void Send(const std::string& topic, const std::string& body) {
    socket.send(zmq::buffer(topic), zmq::send_flags::sndmore);
    socket.send(zmq::buffer(body), zmq::send_flags::none);
  }
  void SendFrame(const std::string& topic, const RepairedFrame& frame, uint64_t epoch = 1) {
    std::string bytes;
    ASSERT_TRUE(proto::EncodeRepaired(topic, epoch, frame, 42, {10, 20, 1, 2, 3, 4}, &bytes).ok());
    Send(topic, bytes);
  }
};

TEST(Subscriber, ReceivesRepairedFramesBitExact) {
  Publisher pub;
  Result<Subscriber> sub = Subscriber::Connect(pub.endpoint, "85_02");
  ASSERT_TRUE(sub.ok()) << sub.status().ToString();
  ASSERT_TRUE(pub.AwaitSubscription("85_02"));

  std::vector<Frame> inputs;
  for (uint64_t s = 0; s < 20; ++s) {
    inputs.push_back(MakeFrame(41, s, 50 + uint32_t(s)));
    pub.SendFrame("85_02", Repair(inputs.back()), 3);
  }
  for (const Frame& input : inputs) {
    Result<std::optional<PublishEvent>> event = sub->Receive(kPatience);
    ASSERT_TRUE(event.ok()) << event.status().ToString();
    ASSERT_TRUE(event->has_value());
    const PublishEvent& e = **event;
    EXPECT_EQ(e.topic, "85_02");
    EXPECT_GT(e.receive_time_ns, 0);
    const proto::PublishedFrame* f = e.frame();
    ASSERT_NE(f, nullptr);
    EXPECT_EQ(f->epoch, 3u);
    EXPECT_EQ(f->send_time_ns, 42);
    EXPECT_EQ(f->timing.receive_time_ns, 10);
    EXPECT_EQ(f->timing.held_frames, 4u);
    EXPECT_EQ(f->frame.input.sequence, input.sequence);
    EXPECT_EQ(f->frame.input.observed, input.observed);
    for (int i = 0; i < input.marker_count(); ++i) {
      if (!input.observed[size_t(i)]) {
        EXPECT_EQ(f->frame.state[size_t(i)], MarkerState::kPredicted);
        EXPECT_EQ(f->frame.position_mm[3 * i + 1], 2.0 * i);
        continue;
      }
      for (int k = 0; k < 3; ++k) {
        ASSERT_TRUE(SameBits(f->frame.position_mm[3 * i + k], input.position_mm[3 * i + k]));
      }
    }
  }
  EXPECT_EQ(sub->counters().messages, 20u);
}

TEST(Subscriber, DeliversDescriptionsAndStreamEnded) {
  Publisher pub;
  Result<Subscriber> sub = Subscriber::Connect(pub.endpoint);
  ASSERT_TRUE(sub.ok());
  ASSERT_TRUE(pub.AwaitSubscription(""));
  std::string bytes;
  ASSERT_TRUE(proto::EncodePublishedDescription(MakeInfo("a", 4), 8, &bytes).ok());
  pub.Send("a", bytes);
  ASSERT_TRUE(proto::EncodeStreamEnded({"a", 8, 100, "end of stream"}, &bytes).ok());
  pub.Send("a", bytes);

  auto event = sub->Receive(kPatience);
  ASSERT_TRUE(event.ok() && event->has_value());
  ASSERT_NE((*event)->description(), nullptr);
  EXPECT_EQ((*event)->description()->info.labels.size(), 4u);
  event = sub->Receive(kPatience);
  ASSERT_TRUE(event.ok() && event->has_value());
  ASSERT_NE((*event)->ended(), nullptr);
  EXPECT_EQ((*event)->ended()->frames_published, 100u);
  EXPECT_EQ((*event)->ended()->reason, "end of stream");
}

TEST(Subscriber, FiltersTopicsExactly) {
  Publisher pub;
  Result<Subscriber> sub = Subscriber::Connect(pub.endpoint, "walk");
  ASSERT_TRUE(sub.ok());
  ASSERT_TRUE(pub.AwaitSubscription("walk"));
  pub.SendFrame("walk2", Repair(MakeFrame(3, 1, 5)));  // prefix match: dropped by us
  pub.SendFrame("run", Repair(MakeFrame(3, 2, 5)));    // dropped by ZeroMQ
  pub.SendFrame("walk", Repair(MakeFrame(3, 3, 5)));
  auto event = sub->Receive(kPatience);
  ASSERT_TRUE(event.ok() && event->has_value()) << event.status().ToString();
  EXPECT_EQ((*event)->topic, "walk");
  EXPECT_EQ((*event)->frame()->frame.input.sequence, 3u);
  EXPECT_EQ(sub->counters().filtered, 1u);
  event = sub->Receive(0ms);
  ASSERT_TRUE(event.ok());
  EXPECT_FALSE(event->has_value());
}

TEST(Subscriber, AllStreamsAndAddedStreams) {
  Publisher pub;
  Result<Subscriber> sub = Subscriber::Connect(pub.endpoint, "a");
  ASSERT_TRUE(sub.ok());
  ASSERT_TRUE(pub.AwaitSubscription("a"));
  ASSERT_TRUE(sub->Subscribe("b").ok());
  ASSERT_TRUE(pub.AwaitSubscription("b"));
  pub.SendFrame("c", Repair(MakeFrame(3, 1, 6)));
  pub.SendFrame("b", Repair(MakeFrame(3, 2, 6)));
  pub.SendFrame("a", Repair(MakeFrame(3, 3, 6)));
  std::vector<std::string> topics;
  PublishEvent event;
  for (int i = 0; i < 2; ++i) {
    Result<bool> got = sub->ReceiveInto(kPatience, &event);
    ASSERT_TRUE(got.ok() && *got);
    topics.push_back(event.topic);
  }
  EXPECT_EQ(topics, (std::vector<std::string>{"b", "a"}));
  EXPECT_FALSE(sub->Subscribe(std::string(65, 'x')).ok());
}

TEST(Subscriber, TimesOutWithAnEmptyResult) {
  Publisher pub;
  Result<Subscriber> sub = Subscriber::Connect(pub.endpoint);
  ASSERT_TRUE(sub.ok());
  auto event = sub->Receive(30ms);
  ASSERT_TRUE(event.ok());
  EXPECT_FALSE(event->has_value());
  event = sub->Receive(0ms);
  ASSERT_TRUE(event.ok());
  EXPECT_FALSE(event->has_value());
  // Nobody publishing at all: same.
  Result<Subscriber> lonely = Subscriber::Connect(DeadEndpoint());
  ASSERT_TRUE(lonely.ok());
  event = lonely->Receive(20ms);
  ASSERT_TRUE(event.ok());
  EXPECT_FALSE(event->has_value());
}

TEST(Subscriber, BadMessagesAreErrorsAndTheNextMessageStillArrives) {
  Publisher pub;
  Result<Subscriber> sub = Subscriber::Connect(pub.endpoint);
  ASSERT_TRUE(sub.ok());
  ASSERT_TRUE(pub.AwaitSubscription(""));
  pub.socket.send(zmq::buffer(std::string("lonely")), zmq::send_flags::none);  // 1 part
  pub.Send("s", "\xff\xff garbage");
  std::string bytes;
  ASSERT_TRUE(proto::EncodeRepaired("other", 1, Repair(MakeFrame(3, 0, 7)), 0, {}, &bytes).ok());
  pub.Send("s", bytes);  // topic and stream id disagree
  pub.SendFrame("s", Repair(MakeFrame(3, 5, 7)));

  auto event = sub->Receive(kPatience);
  ASSERT_FALSE(event.ok());
  EXPECT_EQ(event.status().code(), StatusCode::kCorrupt);
  EXPECT_NE(event.status().message().find("1 part"), std::string::npos);
  event = sub->Receive(kPatience);
  ASSERT_FALSE(event.ok());
  EXPECT_NE(event.status().message().find("topic 's'"), std::string::npos)
      << event.status().message();
  event = sub->Receive(kPatience);
  ASSERT_FALSE(event.ok());
  EXPECT_NE(event.status().message().find("'other'"), std::string::npos);
  event = sub->Receive(kPatience);
  ASSERT_TRUE(event.ok()) << event.status().ToString();
  ASSERT_TRUE(event->has_value());
  EXPECT_EQ((*event)->frame()->frame.input.sequence, 5u);
  EXPECT_EQ(sub->counters().errors, 3u);
}

TEST(Subscriber, ProducerToSubscriberThroughARelayIsBitExact) {
  // Producer -> PULL (test decodes, "repairs" by passing through) -> XPUB -> Subscriber.
  zmq::context_t context;
  zmq::socket_t pull(context, zmq::socket_type::pull);
  const std::string ingest = BindEphemeral(pull);
  Publisher pub;
  Result<Producer> producer = Producer::Connect(ingest);
  Result<Subscriber> sub = Subscriber::Connect(pub.endpoint, "relay");
  ASSERT_TRUE(producer.ok() && sub.ok());
  ASSERT_TRUE(pub.AwaitSubscription("relay"));
  proto::IngestDecoder decoder;
  proto::PublishEncoder encoder;
  proto::Ingest in;
  std::string out;
  for (uint64_t s = 0; s < 10; ++s) {
    const Frame sent = MakeFrame(41, s, 900 + uint32_t(s));
    ASSERT_TRUE(producer->SendFrame("relay", 2, sent).ok());
    const std::string bytes = RecvString(pull);
    ASSERT_TRUE(decoder.DecodeInto(bytes.data(), bytes.size(), &in).ok());
    const auto& f = std::get<proto::IngestFrame>(in);
    ASSERT_TRUE(encoder.EncodeRepaired("relay", 2, Repair(f.frame), f.send_time_ns, {}, &out).ok());
    pub.Send("relay", out);
    auto event = sub->Receive(kPatience);
    ASSERT_TRUE(event.ok() && event->has_value());
    const proto::PublishedFrame* got = (*event)->frame();
    EXPECT_EQ(got->send_time_ns, f.send_time_ns);
    for (int i = 0; i < 41; ++i) {
      if (!sent.observed[size_t(i)]) continue;
      for (int k = 0; k < 3; ++k) {
        ASSERT_TRUE(SameBits(got->frame.position_mm[3 * i + k], sent.position_mm[3 * i + k]));
      }
    }
  }
}

// ---------------------------------------------------------- control client

// A REP server on a thread: answers each request with `answer(request)`.
class FakeControlServer {
 public:
  template <typename Answer>
  explicit FakeControlServer(Answer answer) {
    endpoint_ = BindEphemeral(socket_);
    thread_ = std::thread([this, answer] {
      while (!stop_) {
        if (!WaitReadable(socket_, 20ms)) continue;
        zmq::message_t request;
        if (!socket_.recv(request, zmq::recv_flags::dontwait)) continue;
        ++requests_;
        const std::string reply = answer(request.to_string(), requests_.load());
        socket_.send(zmq::buffer(reply), zmq::send_flags::none);
      }
    });
  }
  ~FakeControlServer() {
    stop_ = true;
    thread_.join();
  }
  const std::string& endpoint() const { return endpoint_; }
  int requests() const { return requests_; }

 private:
  zmq::context_t context_;
  zmq::socket_t socket_{context_, zmq::socket_type::rep};
  std::string endpoint_;
  std::atomic<bool> stop_{false};
  std::atomic<int> requests_{0};
  std::thread thread_;
};

std::string StatusReplyFor(const std::string& request_bytes) {
  Result<mend::v1::ControlRequest> request =
      proto::DecodeControlRequest(request_bytes.data(), request_bytes.size());
  mend::v1::ControlReply reply;
  if (!request.ok()) {
    reply.set_ok(false);
    reply.set_error(request.status().message());
  } else if (request->has_status()) {
    reply.set_ok(true);
    reply.mutable_status()->set_version("test");
    mend::v1::StreamStats* s = reply.mutable_status()->add_streams();
    s->set_stream_id(request->status().stream_id().empty() ? "all"
                                                           : request->status().stream_id());
    s->set_frames_out(810);
  } else {
    reply.set_ok(false);
    reply.set_error("unknown stream '" + request->reset().stream_id() + "'");
  }
  std::string out;
  EXPECT_TRUE(proto::EncodeControlReply(reply, &out).ok());
  return out;
}

TEST(ControlClient, StatusAndResetAgainstARepSocket) {
  FakeControlServer server([](const std::string& req, int) { return StatusReplyFor(req); });
  Result<ControlClient> control = ControlClient::Connect(server.endpoint());
  ASSERT_TRUE(control.ok()) << control.status().ToString();
  Result<mend::v1::StatusReply> status = control->Status("85_02");
  ASSERT_TRUE(status.ok()) << status.status().ToString();
  EXPECT_EQ(status->version(), "test");
  ASSERT_EQ(status->streams_size(), 1);
  EXPECT_EQ(status->streams(0).stream_id(), "85_02");
  EXPECT_EQ(status->streams(0).frames_out(), 810u);
  status = control->Status();
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status->streams(0).stream_id(), "all");

  Result<mend::v1::ResetStreamReply> reset = control->Reset("nope");
  ASSERT_FALSE(reset.ok());
  EXPECT_EQ(reset.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(reset.status().message().find("unknown stream 'nope'"), std::string::npos);
  EXPECT_FALSE(control->Reset("").ok());  // refused locally
  EXPECT_EQ(server.requests(), 3);
  EXPECT_EQ(control->socket_resets(), 0u);
}

TEST(ControlClient, DeadDaemonTimesOutAndTheSocketRecovers) {
  ControlClientOptions options;
  options.timeout = 100ms;
  Result<ControlClient> control = ControlClient::Connect(DeadEndpoint(), options);
  ASSERT_TRUE(control.ok());
  for (int i = 1; i <= 2; ++i) {
    Result<mend::v1::StatusReply> status = control->Status();
    ASSERT_FALSE(status.ok());
    EXPECT_EQ(status.status().code(), StatusCode::kUnavailable);
    EXPECT_NE(status.status().message().find("no reply"), std::string::npos);
    EXPECT_EQ(control->socket_resets(), uint64_t(i));
  }
}

TEST(ControlClient, LateReplyToAnAbandonedRequestIsNotTakenForTheNextOne) {
  // The server holds its first reply until the client has given up on it,
  // then answers it late, then answers the second request normally.
  std::atomic<bool> client_gave_up{false};
  FakeControlServer server([&](const std::string& req, int) {
    // Keyed on the request, not its arrival: if "x" never got through before
    // the client gave up, "y" must still be answered normally.
    Result<mend::v1::ControlRequest> decoded = proto::DecodeControlRequest(req.data(), req.size());
    if (decoded.ok() && decoded->has_status() && decoded->status().stream_id() == "x") {
      while (!client_gave_up) std::this_thread::sleep_for(1ms);
      mend::v1::ControlReply stale;
      stale.set_ok(true);
      stale.mutable_status()->set_version("stale");
      std::string out;
      EXPECT_TRUE(proto::EncodeControlReply(stale, &out).ok());
      return out;
    }
    return StatusReplyFor(req);
  });
  ControlClientOptions options;
  options.timeout = 100ms;
  Result<ControlClient> control = ControlClient::Connect(server.endpoint(), options);
  ASSERT_TRUE(control.ok());
  Result<mend::v1::StatusReply> first = control->Status("x");
  EXPECT_EQ(first.status().code(), StatusCode::kUnavailable);
  client_gave_up = true;
  // The stale reply must never come back as the answer to a later request.
  // (Retried because a loaded machine may exceed the 100 ms timeout again.)
  Result<mend::v1::StatusReply> second = control->Status("y");
  for (int attempt = 0; attempt < 50 && !second.ok(); ++attempt) second = control->Status("y");
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  EXPECT_EQ(second->version(), "test");
  EXPECT_EQ(second->streams(0).stream_id(), "y");
}

TEST(ControlClient, GarbageReplyIsCorrupt) {
  FakeControlServer server([](const std::string&, int) { return std::string("\xff\xff"); });
  Result<ControlClient> control = ControlClient::Connect(server.endpoint());
  ASSERT_TRUE(control.ok());
  Result<mend::v1::StatusReply> status = control->Status();
  ASSERT_FALSE(status.ok());
  EXPECT_EQ(status.status().code(), StatusCode::kCorrupt);
}

TEST(ControlClient, OptionsAreValidated) {
  ControlClientOptions options;
  options.timeout = 0ms;
  Result<ControlClient> control = ControlClient::Connect("tcp://127.0.0.1:1", options);
  ASSERT_FALSE(control.ok());
  EXPECT_NE(control.status().message().find("timeout"), std::string::npos);
}

}  // namespace
}  // namespace mend::client
