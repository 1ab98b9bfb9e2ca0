// mendd with CURVE on every socket, as a real process on loopback: keys made
// by `mend keygen`, an allowlisted producer and subscriber get a stream
// through bit for bit; a producer with another key, a plain producer and a
// plain subscriber get nothing through and the refused handshakes are counted
// in status; a secret key file readable by others stops mendd (exit 2); the
// control socket answers status to every allowed client but resets only for
// admin keys.
#include <sys/stat.h>

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <thread>

#include "client/control_client.h"
#include "client/producer.h"
#include "mendd_process.h"
#include "stream_collector.h"

namespace mend::integration {
namespace {

using namespace std::chrono_literals;
using streaming::Motion;

// The key in a file written by `mend keygen` (first line not a "# " comment).
std::string KeyIn(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line))
    if (!line.empty() && line.rfind("# ", 0) != 0) return line.substr(0, 40);
  ADD_FAILURE() << "no key in " << path;
  return "";
}

struct Keys {
  std::string dir;
  std::string daemon_public;

  // `mend keygen DIR/NAME`; the client's CurveKeys for this daemon.
  client::CurveKeys Make(const std::string& name, const std::string& subdir = "") const {
    const std::string base = dir + "/" + (subdir.empty() ? "" : subdir + "/") + name;
    std::string out;
    auto code = RunMend({"keygen", base}, &out);
    EXPECT_TRUE(code.ok() && *code == 0) << out;
    return client::CurveKeys{daemon_public, KeyIn(base + ".pub"), KeyIn(base + ".key")};
  }
};

// The daemon's key pair, a "clients" directory with alice's public key, an
// "admins" directory with root's; mallory's key is made but not allowed.
struct CurveSetup {
  Keys keys;
  client::CurveKeys alice, root, mallory;
  std::vector<std::string> flags;
};

CurveSetup MakeSetup(const std::string& name) {
  CurveSetup s;
  s.keys.dir = TempDir(name);
  std::string out;
  auto code = RunMend({"keygen", s.keys.dir + "/mendd"}, &out);
  EXPECT_TRUE(code.ok() && *code == 0) << out;
  s.keys.daemon_public = KeyIn(s.keys.dir + "/mendd.pub");
  std::filesystem::create_directories(s.keys.dir + "/clients");
  std::filesystem::create_directories(s.keys.dir + "/admins");
  std::filesystem::create_directories(s.keys.dir + "/others");
  for (const char* d : {"", "/clients", "/admins", "/others"}) chmod((s.keys.dir + d).c_str(), 0755);
  s.alice = s.keys.Make("alice", "clients");
  s.root = s.keys.Make("root", "admins");
  s.mallory = s.keys.Make("mallory", "others");
  s.flags = {"--log-level",        "info",
             "--curve-secret-key", s.keys.dir + "/mendd.key",
             "--curve-clients",    s.keys.dir + "/clients",
             "--control-admin-keys", s.keys.dir + "/admins",
             "--log-interval-ms",  "100"};
  return s;
}

client::ProducerOptions ProducerWith(const client::CurveKeys& curve) {
  client::ProducerOptions options;
  options.curve = curve;
  options.linger_ms = 0;
  options.send_timeout_ms = 100;
  return options;
}

// Starts throwaway streams until the collector sees one (its subscription
// reached mendd).
void Handshake(StreamCollector& collector, const std::string& ingest, const client::CurveKeys& curve) {
  auto producer = client::Producer::Connect(ingest, ProducerWith(curve));
  ASSERT_TRUE(producer.ok());
  streaming::StreamInfo probe;
  probe.labels = {"a"};
  probe.rate_hz = 100;
  for (int i = 0; i < 400; ++i) {
    probe.stream_id = "probe-" + std::to_string(i);
    ASSERT_TRUE(producer->SendDescription(probe, 1, client::SendMode::kDontWait).ok());
    if (collector.WaitFor([](const auto& s) {
          for (const auto& [id, st] : s)
            if (id.rfind("probe-", 0) == 0 && st.descriptions > 0) return true;
          return false;
        }, 50ms))
      return;
  }
  FAIL() << "the subscriber never saw mendd's messages";
}

void SendRecording(const std::string& ingest, const client::CurveKeys& curve, const std::string& id,
                   const Motion& motion, int frames) {
  client::ProducerOptions options = ProducerWith(curve);
  options.linger_ms = 30000;
  options.send_timeout_ms = 30000;
  auto producer = client::Producer::Connect(ingest, options);
  ASSERT_TRUE(producer.ok());
  streaming::StreamInfo info;
  info.stream_id = id;
  info.labels = motion.labels;
  info.rate_hz = motion.rate_hz;
  auto r = producer->SendDescription(info, 1);
  ASSERT_TRUE(r.ok() && r->has_value());
  for (int f = 0; f < frames; ++f) {
    auto s = producer->SendFrame(id, 1, motion.FrameAt(f));
    ASSERT_TRUE(s.ok() && s->has_value()) << "frame " << f;
  }
  r = producer->SendEnd(id, 1, static_cast<uint64_t>(frames - 1));
  ASSERT_TRUE(r.ok() && r->has_value());
}

// Every frame once, in order, observed values bit for bit.
void ExpectComplete(const CollectedStream& s, const Motion& motion, int frames) {
  ASSERT_EQ(s.frames.size(), size_t(frames));
  for (int f = 0; f < frames; ++f) {
    const CollectedFrame& c = s.frames[size_t(f)];
    ASSERT_EQ(c.sequence, uint64_t(f));
    ASSERT_EQ(c.state.size(), size_t(motion.marker_count()));
    for (int m = 0; m < motion.marker_count(); ++m) {
      if (!motion.observed(f, m)) {
        ASSERT_NE(c.state[size_t(m)], streaming::MarkerState::kObserved) << "frame " << f;
        continue;
      }
      ASSERT_EQ(c.state[size_t(m)], streaming::MarkerState::kObserved) << "frame " << f;
      for (int k = 0; k < 3; ++k)
        ASSERT_EQ(c.position_mm[size_t(3 * m + k)], static_cast<float>(motion.position_mm(f, 3 * m + k)))
            << "frame " << f << " marker " << m;
    }
  }
}

uint64_t GlobalReject(const mend::v1::StatusReply& status, const std::string& cause) {
  for (const auto& r : status.rejects())
    if (r.cause() == cause) return r.count();
  return 0;
}

Result<mend::v1::StatusReply> StatusAs(const Mendd& daemon, const client::CurveKeys& curve) {
  client::ControlClientOptions options;
  options.curve = curve;
  options.timeout = 5s;
  auto control = client::ControlClient::Connect(daemon.control(), options);
  if (!control.ok()) return control.status();
  return control->Status("");
}

// Waits until status (as `curve`) satisfies `pred`.
template <typename Pred>
bool StatusEventually(const Mendd& daemon, const client::CurveKeys& curve, Pred pred) {
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (std::chrono::steady_clock::now() < deadline) {
    auto s = StatusAs(daemon, curve);
    if (s.ok() && pred(*s)) return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

TEST(MenddCurve, AllowlistedClientsGetTheStreamBitExactWhileStrangersGetNothing) {
  CurveSetup setup = MakeSetup("curve-stream");
  auto daemon = Mendd::Start(setup.flags);
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  auto motion = LoadForStreaming(BundledRecording());
  ASSERT_TRUE(motion.ok()) << motion.status().ToString();
  const int frames = std::min(motion->frame_count(), 600);

  StreamCollector alice(daemon->publish(), "", setup.alice);
  StreamCollector mallory_sub(daemon->publish(), "", setup.mallory);
  StreamCollector plain_sub(daemon->publish());
  ASSERT_TRUE(alice.ok() && mallory_sub.ok() && plain_sub.ok());
  Handshake(alice, daemon->ingest(), setup.alice);

  // Intruders keep trying for the whole run: a producer with a key that is
  // not allowed, and one without CURVE. Their streams must never appear.
  std::atomic<bool> stop{false};
  auto intrude = [&](const client::CurveKeys& curve, const std::string& id) {
    auto producer = client::Producer::Connect(daemon->ingest(), ProducerWith(curve));
    ASSERT_TRUE(producer.ok());
    streaming::StreamInfo info;
    info.stream_id = id;
    info.labels = motion->labels;
    info.rate_hz = motion->rate_hz;
    for (uint64_t f = 0; !stop.load(); ++f) {
      (void)producer->SendDescription(info, 1, client::SendMode::kDontWait);
      (void)producer->SendFrame(id, 1, motion->FrameAt(int(f % uint64_t(frames))),
                                client::SendMode::kDontWait);
      std::this_thread::sleep_for(2ms);
    }
  };
  std::thread mallory(intrude, setup.mallory, "mallory");
  std::thread plain(intrude, client::CurveKeys{}, "plain");

  SendRecording(daemon->ingest(), setup.alice, "alice", *motion, frames);
  ASSERT_TRUE(alice.WaitForEnd("alice", 60s));
  // Both kinds of refusal are counted in status, per socket.
  EXPECT_TRUE(StatusEventually(*daemon, setup.alice, [](const mend::v1::StatusReply& s) {
    return GlobalReject(s, "handshake_refused_ingest") >= 1 &&
           GlobalReject(s, "handshake_failed_ingest") >= 1 &&
           GlobalReject(s, "handshake_refused_publish") >= 1 &&
           GlobalReject(s, "handshake_failed_publish") >= 1;
  }));
  stop = true;
  mallory.join();
  plain.join();

  const auto streams = alice.Snapshot();
  ASSERT_TRUE(streams.count("alice"));
  ExpectComplete(streams.at("alice"), *motion, frames);
  EXPECT_FALSE(streams.count("mallory"));
  EXPECT_FALSE(streams.count("plain"));
  auto status = StatusAs(*daemon, setup.alice);
  ASSERT_TRUE(status.ok()) << status.status().ToString();
  for (const auto& s : status->streams()) {
    EXPECT_NE(s.stream_id(), "mallory");
    EXPECT_NE(s.stream_id(), "plain");
  }
  // Subscribers without an allowed key saw nothing at all.
  EXPECT_TRUE(mallory_sub.Snapshot().empty());
  EXPECT_TRUE(plain_sub.Snapshot().empty());
  // A control client without an allowed key gets no answer.
  client::ControlClientOptions plain_control;
  plain_control.timeout = 300ms;
  auto control = client::ControlClient::Connect(daemon->control(), plain_control);
  ASSERT_TRUE(control.ok());
  EXPECT_EQ(control->Status("").status().code(), StatusCode::kUnavailable);
  plain_control.curve = setup.mallory;
  control = client::ControlClient::Connect(daemon->control(), plain_control);
  ASSERT_TRUE(control.ok());
  EXPECT_EQ(control->Status("").status().code(), StatusCode::kUnavailable);

  const std::string log = daemon->Log();
  EXPECT_NE(log.find("refused a CURVE handshake"), std::string::npos) << log;
  EXPECT_NE(log.find(setup.mallory.client_public_key), std::string::npos) << log;
  EXPECT_NE(log.find("ingest socket: a handshake failed"), std::string::npos) << log;
}

TEST(MenddCurve, SecretKeyFileReadableByOthersStopsMenddWithExitCode2) {
  CurveSetup setup = MakeSetup("curve-mode");
  const std::string key = setup.keys.dir + "/mendd.key";
  ASSERT_EQ(chmod(key.c_str(), 0644), 0);
  const std::string log = setup.keys.dir + "/mendd.log";
  std::vector<std::string> argv = {MENDD_PATH, "--ingest", "tcp://127.0.0.1:*", "--publish",
                                   "tcp://127.0.0.1:*", "--control", "tcp://127.0.0.1:*"};
  argv.insert(argv.end(), setup.flags.begin(), setup.flags.end());
  auto p = Process::Spawn(argv, "", log);
  ASSERT_TRUE(p.ok());
  auto code = p->Wait(20s);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 2);
  const std::string text = ReadFile(log);
  EXPECT_NE(text.find(key), std::string::npos) << text;
  EXPECT_NE(text.find("0644"), std::string::npos) << text;
  // With 0600 the same command starts.
  ASSERT_EQ(chmod(key.c_str(), 0600), 0);
  auto daemon = Mendd::Start(setup.flags);
  EXPECT_TRUE(daemon.ok()) << daemon.status().ToString();
}

TEST(MenddCurve, ControlResetNeedsAnAdminKeyWhileStatusIsOpenToClients) {
  CurveSetup setup = MakeSetup("curve-control");
  auto daemon = Mendd::Start(setup.flags);
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  auto motion = LoadForStreaming(BundledRecording());
  ASSERT_TRUE(motion.ok());
  {
    auto producer = client::Producer::Connect(daemon->ingest(), ProducerWith(setup.alice));
    ASSERT_TRUE(producer.ok());
    streaming::StreamInfo info;
    info.stream_id = "s";
    info.labels = motion->labels;
    info.rate_hz = motion->rate_hz;
    ASSERT_TRUE(producer->SendDescription(info, 1).ok());
    for (int f = 0; f < 20; ++f) ASSERT_TRUE(producer->SendFrame("s", 1, motion->FrameAt(f)).ok());
    ASSERT_TRUE(StatusEventually(*daemon, setup.alice, [](const mend::v1::StatusReply& s) {
      return s.streams_size() == 1 && s.streams(0).frames_in() == 20;
    }));
  }
  client::ControlClientOptions options;
  options.timeout = 5s;
  options.curve = setup.alice;
  auto reader = client::ControlClient::Connect(daemon->control(), options);
  ASSERT_TRUE(reader.ok());
  auto status = reader->Status("s");
  ASSERT_TRUE(status.ok()) << status.status().ToString();
  auto refused = reader->Reset("s");
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.status().message().find("permission denied"), std::string::npos)
      << refused.status().message();
  EXPECT_NE(refused.status().message().find("control-admin-keys"), std::string::npos)
      << refused.status().message();
  status = reader->Status("");
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(GlobalReject(*status, "reset_refused"), 1u);

  options.curve = setup.root;
  auto admin = client::ControlClient::Connect(daemon->control(), options);
  ASSERT_TRUE(admin.ok());
  auto reset = admin->Reset("s");
  ASSERT_TRUE(reset.ok()) << reset.status().ToString();
  EXPECT_EQ(reset->stream_id(), "s");
  status = admin->Status("");
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(GlobalReject(*status, "reset_refused"), 1u);
  // An admin key opens the control socket only, not ingest.
  auto root_producer = client::Producer::Connect(daemon->ingest(), ProducerWith(setup.root));
  ASSERT_TRUE(root_producer.ok());
  streaming::StreamInfo info;
  info.stream_id = "root-stream";
  info.labels = {"a"};
  info.rate_hz = 100;
  EXPECT_TRUE(StatusEventually(*daemon, setup.alice, [&](const mend::v1::StatusReply& s) {
    (void)root_producer->SendDescription(info, 1, client::SendMode::kDontWait);
    return GlobalReject(s, "handshake_refused_ingest") >= 1;
  }));
  status = admin->Status("");
  ASSERT_TRUE(status.ok());
  for (const auto& s : status->streams()) EXPECT_NE(s.stream_id(), "root-stream");
  EXPECT_NE(daemon->Log().find("refused a reset of stream 's'"), std::string::npos) << daemon->Log();

  // `mend status` with the same keys as files.
  std::string out;
  auto code = RunMend({"status", "--control", daemon->control(), "--curve-server-key",
                       setup.keys.dir + "/mendd.pub", "--curve-key", setup.keys.dir + "/clients/alice"},
                      &out);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 0) << out;
  EXPECT_NE(out.find("reset_refused 1"), std::string::npos) << out;
  code = RunMend({"status", "--control", daemon->control(), "--timeout-ms", "300"}, &out);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 1) << out;  // plain: no answer
}

TEST(MenddCurve, MendReplayAndRecordWithKeyFilesThroughACurveDaemon) {
  CurveSetup setup = MakeSetup("curve-tool");
  auto daemon = Mendd::Start(setup.flags);
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  const std::string dir = setup.keys.dir;
  const std::vector<std::string> alice = {"--curve-server-key", dir + "/mendd.pub", "--curve-key",
                                          dir + "/clients/alice"};
  std::vector<std::string> record = {MEND_TOOL_PATH, "record", "--from", daemon->publish(),
                                     "--stream", "tool", "--out", dir + "/recorded.csv",
                                     "--timeout-ms", "60000"};
  record.insert(record.end(), alice.begin(), alice.end());
  auto recorder = Process::Spawn(record, dir + "/record.out", dir + "/record.err");
  ASSERT_TRUE(recorder.ok());
  std::this_thread::sleep_for(kSubscriptionSettle);  // the recorder subscribes
  std::vector<std::string> replay = {"replay", BundledRecording(), "--to", daemon->ingest(),
                                     "--stream", "tool", "--speed", "0"};
  replay.insert(replay.end(), alice.begin(), alice.end());
  std::string out;
  auto code = RunMend(replay, &out);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 0) << out;
  code = recorder->Wait(60s);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 0) << ReadFile(dir + "/record.err");
  EXPECT_NE(ReadFile(dir + "/record.out").find("recorded 810 frames"), std::string::npos)
      << ReadFile(dir + "/record.out") << ReadFile(dir + "/record.err");
  // Half the flags is bad usage.
  code = RunMend({"status", "--control", daemon->control(), "--curve-key", dir + "/clients/alice"},
                 &out);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 2) << out;
}

TEST(MenddCurve, KeygenWritesPublicAndPrivateModesAndRefusesToOverwrite) {
  const std::string dir = TempDir("keygen");
  std::string out;
  auto code = RunMend({"keygen", dir + "/k"}, &out);
  ASSERT_TRUE(code.ok());
  ASSERT_EQ(*code, 0) << out;
  struct stat pub {}, key {};
  ASSERT_EQ(stat((dir + "/k.pub").c_str(), &pub), 0);
  ASSERT_EQ(stat((dir + "/k.key").c_str(), &key), 0);
  EXPECT_EQ(pub.st_mode & 0777, 0644u);
  EXPECT_EQ(key.st_mode & 0777, 0600u);
  const std::string public_key = KeyIn(dir + "/k.pub");
  EXPECT_EQ(public_key.size(), 40u);
  EXPECT_NE(out.find(public_key), std::string::npos) << out;
  EXPECT_NE(KeyIn(dir + "/k.key"), public_key);
  code = RunMend({"keygen", dir + "/k"}, &out);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 1) << out;
  EXPECT_NE(out.find("--force"), std::string::npos) << out;
  EXPECT_EQ(KeyIn(dir + "/k.pub"), public_key);
  code = RunMend({"keygen", dir + "/k", "--force"}, &out);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 0) << out;
  EXPECT_NE(KeyIn(dir + "/k.pub"), public_key);
  code = RunMend({"keygen"}, &out);
  ASSERT_TRUE(code.ok());
  EXPECT_EQ(*code, 2) << out;
}

TEST(MenddCurve, PlainResetFollowsControlAllowReset) {
  // Default (auto) on loopback without CURVE: allowed. "no": refused.
  for (const char* allow : {"auto", "no"}) {
    auto daemon = Mendd::Start({"--log-level", "warn", "--control-allow-reset", allow});
    ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
    auto producer = client::Producer::Connect(daemon->ingest());
    ASSERT_TRUE(producer.ok());
    streaming::StreamInfo info;
    info.stream_id = "s";
    info.labels = {"a"};
    info.rate_hz = 100;
    ASSERT_TRUE(producer->SendDescription(info, 1).ok());
    ASSERT_TRUE(StatusEventually(*daemon, {}, [](const mend::v1::StatusReply& s) {
      return s.streams_size() == 1;
    }));
    auto control = client::ControlClient::Connect(daemon->control());
    ASSERT_TRUE(control.ok());
    auto reset = control->Reset("s");
    if (std::string(allow) == "auto") {
      EXPECT_TRUE(reset.ok()) << reset.status().ToString();
    } else {
      ASSERT_FALSE(reset.ok());
      EXPECT_NE(reset.status().message().find("control-allow-reset"), std::string::npos)
          << reset.status().message();
      auto status = control->Status("");
      ASSERT_TRUE(status.ok());
      EXPECT_EQ(GlobalReject(*status, "reset_refused"), 1u);
    }
  }
}

TEST(MenddCurve, NonLoopbackBindWarnsOnlyWithoutCurve) {
  CurveSetup setup = MakeSetup("curve-warn");
  const std::string any = "tcp://0.0.0.0:*";
  {
    auto daemon = Mendd::Start({"--log-level", "info"}, any, any, any);
    ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
    EXPECT_NE(daemon->Log().find("has no CURVE security"), std::string::npos) << daemon->Log();
  }
  auto daemon = Mendd::Start(setup.flags, any, any, any);
  ASSERT_TRUE(daemon.ok()) << daemon.status().ToString();
  EXPECT_EQ(daemon->Log().find("has no CURVE security"), std::string::npos) << daemon->Log();
  EXPECT_NE(daemon->Log().find("CURVE on every socket"), std::string::npos) << daemon->Log();
}

}  // namespace
}  // namespace mend::integration
