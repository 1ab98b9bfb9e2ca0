// The cross-language check: tools/python/mend_subscriber.py, written against
// proto/mend/v1/mend.proto alone (it runs protoc --python_out at start), reads
// repaired frames that the C++ codec encoded and a PUB socket in this test
// published. It runs under the system interpreter with Debian's python3-zmq
// and python3-protobuf.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include <zmq.hpp>

#include "mend/v1/mend.pb.h"
#include "proto/codec.h"

namespace mend::client {
namespace {

using namespace std::chrono_literals;
using streaming::Frame;
using streaming::MarkerState;
using streaming::RepairedFrame;

constexpr const char* kPython = "/usr/bin/python3";
const std::string kScript = MEND_SOURCE_DIR "/tools/python/mend_subscriber.py";

// The Python side hashes exactly this: FNV-1a 64 over the little-endian
// float32 bytes of RepairedFrame.position_mm as it came off the wire.
std::string Fnv1a64OfWirePositions(const std::string& publish_bytes) {
  mend::v1::PublishMessage m;
  EXPECT_TRUE(m.ParseFromString(publish_bytes));
  uint64_t h = 0xcbf29ce484222325ull;
  for (float v : m.frame().position_mm()) {
    unsigned char b[4];
    std::memcpy(b, &v, 4);  // x86-64 is little endian, as the wire
    for (unsigned char c : b) {
      h ^= c;
      h *= 0x100000001b3ull;
    }
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

// The value of "key" in a flat JSON line printed with sorted keys and no spaces.
std::string Field(const std::string& line, const std::string& key) {
  const std::string needle = "\"" + key + "\":";
  size_t at = line.find(needle);
  if (at == std::string::npos) return "<missing " + key + ">";
  at += needle.size();
  size_t end = at;
  if (line[at] == '"') {
    end = line.find('"', at + 1);
    return line.substr(at + 1, end - at - 1);
  }
  int depth = 0;
  while (end < line.size()) {
    const char c = line[end];
    if (c == '[' || c == '{') ++depth;
    if (c == ']' || c == '}') {
      if (depth == 0) break;
      --depth;
    }
    if (c == ',' && depth == 0) break;
    ++end;
  }
  return line.substr(at, end - at);
}

Frame MakeFrame(int markers, uint64_t sequence, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> coord(-2000.0f, 2000.0f);
  Frame f;
  f.sequence = sequence;
  f.capture_time_ns = static_cast<int64_t>(sequence) * 8'333'333;
  f.position_mm = Eigen::VectorXd::Zero(3 * markers);
  f.observed.assign(static_cast<size_t>(markers), 1);
  for (int i = 0; i < markers; ++i) {
    if (i > 0 && rng() % 4 == 0) {
      f.observed[size_t(i)] = 0;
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
    if (input.observed[size_t(i)]) {
      r.state.push_back(MarkerState::kObserved);
    } else {
      r.state.push_back(i % 2 ? MarkerState::kFilled : MarkerState::kUnrecoverable);
      if (r.state.back() == MarkerState::kFilled) r.position_mm.segment<3>(3 * i).setConstant(0.1 * i);
    }
  }
  return r;
}

// Runs the script in the background (its own process, stdout on a pipe) and
// collects its lines. A test that fails early stops it with SIGTERM, which the
// script answers by printing its summary and exiting.
class Script {
 public:
  explicit Script(const std::string& args) {
    const std::string command = "exec " + std::string(kPython) + " " + kScript + " " + args;
    int fds[2];
    if (pipe(fds) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(fds[1], STDOUT_FILENO);
      close(fds[0]);
      close(fds[1]);
      execl("/bin/sh", "sh", "-c", command.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    close(fds[1]);
    if (pid_ < 0) {
      close(fds[0]);
      return;
    }
    out_ = fdopen(fds[0], "r");
  }
  ~Script() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      Wait();
    }
    if (out_) std::fclose(out_);
  }
  bool started() const { return out_ != nullptr; }
  std::string ReadLine() {
    char buffer[65536];
    if (!out_ || !std::fgets(buffer, sizeof buffer, out_)) return "";
    std::string line(buffer);
    if (!line.empty() && line.back() == '\n') line.pop_back();
    return line;
  }
  // Reads to the end; returns the exit status.
  int Finish(std::vector<std::string>* lines) {
    for (std::string line = ReadLine(); !line.empty(); line = ReadLine()) lines->push_back(line);
    return Wait();
  }

 private:
  int Wait() {
    int status = 0;
    if (pid_ <= 0 || waitpid(pid_, &status, 0) != pid_) return -1;
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  pid_t pid_ = -1;
  FILE* out_ = nullptr;
};

struct Publisher {
  zmq::context_t context;
  zmq::socket_t socket{context, zmq::socket_type::xpub};
  std::string endpoint;
  Publisher() {
    socket.bind("tcp://127.0.0.1:*");
    endpoint = socket.get(zmq::sockopt::last_endpoint);
  }
  // Python start-up and protoc take a moment: this bounds a failure only.
  bool AwaitSubscription(const std::string& topic) {
    zmq_pollitem_t item{socket.handle(), 0, ZMQ_POLLIN, 0};
    while (zmq_poll(&item, 1, 60'000) > 0) {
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
};

void RequirePython() {
  ASSERT_EQ(access(kPython, X_OK), 0)
      << kPython << " is missing: run scripts/install-deps.sh (python3, python3-zmq, python3-protobuf)";
  ASSERT_EQ(access(kScript.c_str(), R_OK), 0) << kScript;
}

TEST(PythonSubscriber, ReadsRepairedFramesEncodedByTheCppCodec) {
  RequirePython();
  Publisher pub;
  Script script("--endpoint " + pub.endpoint + " --stream walk --count 4 --idle-timeout 60");
  ASSERT_TRUE(script.started());
  ASSERT_TRUE(pub.AwaitSubscription("walk")) << "the script never subscribed";

  std::string bytes;
  streaming::StreamInfo info;
  info.stream_id = "walk";
  info.labels = {"LFWT", "RFWT", "LBWT", "RBWT", "C7"};
  info.rate_hz = 120.0;
  info.source = "python subscriber test";
  ASSERT_TRUE(proto::EncodePublishedDescription(info, 11, &bytes).ok());
  pub.Send("walk", bytes);

  std::vector<std::string> expected_hashes;
  std::vector<RepairedFrame> sent;
  for (uint64_t s = 0; s < 4; ++s) {
    sent.push_back(Repair(MakeFrame(5, 100 + s, 7 + uint32_t(s))));
    // The first two released by a later frame's arrival, the last two by the end.
    const int64_t release = s < 2 ? 1100 : 0;
    ASSERT_TRUE(
        proto::EncodeRepaired("walk", 11, sent.back(), 0, {1000, 1250, 0, 0, 0, 2, release}, &bytes)
            .ok());
    if (s == 1) {
      // Same prefix, another stream: ZeroMQ delivers it, the script must drop it.
      std::string other;
      ASSERT_TRUE(proto::EncodeRepaired("walk2", 11, sent.back(), 0, {}, &other).ok());
      pub.Send("walk2", other);
    }
    pub.Send("walk", bytes);
    expected_hashes.push_back(Fnv1a64OfWirePositions(bytes));
  }

  std::vector<std::string> lines;
  ASSERT_EQ(script.Finish(&lines), 0);
  ASSERT_EQ(lines.size(), 6u) << "description, 4 frames, summary";
  EXPECT_EQ(Field(lines[0], "event"), "description");
  EXPECT_EQ(Field(lines[0], "markers"), "5");
  EXPECT_EQ(Field(lines[0], "epoch"), "11");
  EXPECT_EQ(Field(lines[0], "labels"), "[\"LFWT\",\"RFWT\",\"LBWT\"]");
  for (size_t i = 0; i < 4; ++i) {
    const std::string& line = lines[1 + i];
    SCOPED_TRACE(line);
    EXPECT_EQ(Field(line, "event"), "frame");
    EXPECT_EQ(Field(line, "stream_id"), "walk");
    EXPECT_EQ(Field(line, "sequence"), std::to_string(100 + i));
    EXPECT_EQ(Field(line, "markers"), "5");
    EXPECT_EQ(Field(line, "position_fnv1a"), expected_hashes[i]);
    EXPECT_EQ(Field(line, "added_latency_ns"), "250");
    EXPECT_EQ(Field(line, "held_frames"), "2");
    EXPECT_EQ(Field(line, "release_latency_ns"), i < 2 ? "150" : "<missing release_latency_ns>");
    int observed = 0, filled = 0, unrecoverable = 0;
    for (MarkerState s : sent[i].state) {
      observed += s == MarkerState::kObserved;
      filled += s == MarkerState::kFilled;
      unrecoverable += s == MarkerState::kUnrecoverable;
    }
    EXPECT_EQ(Field(line, "observed"), std::to_string(observed));
    EXPECT_EQ(Field(line, "filled"), std::to_string(filled));
    EXPECT_EQ(Field(line, "unrecoverable"), std::to_string(unrecoverable));
    // Marker 0 is always observed: Python's repr of the float32 value parses
    // back to the same float.
    const std::string first = Field(line, "first_position_mm");
    float x = 0;
    ASSERT_EQ(std::sscanf(first.c_str(), "[%f", &x), 1) << first;
    EXPECT_EQ(x, static_cast<float>(sent[i].position_mm[0]));
  }
  const std::string& summary = lines.back();
  EXPECT_EQ(Field(summary, "event"), "summary");
  EXPECT_EQ(Field(summary, "frames"), "4");
  EXPECT_EQ(Field(summary, "descriptions"), "1");
  EXPECT_EQ(Field(summary, "filtered"), "1");
  EXPECT_EQ(Field(summary, "errors"), "0");
}

TEST(PythonSubscriber, SummaryModeStopsAtStreamEndedAndCountsBadMessages) {
  RequirePython();
  Publisher pub;
  Script script("--endpoint " + pub.endpoint + " --summary --until-ended --idle-timeout 60");
  ASSERT_TRUE(script.started());
  ASSERT_TRUE(pub.AwaitSubscription(""));
  std::string bytes;
  for (uint64_t s = 0; s < 3; ++s) {
    const std::string id = s == 2 ? "b" : "a";
    ASSERT_TRUE(proto::EncodeRepaired(id, 1, Repair(MakeFrame(4, s, 3)), 0, {}, &bytes).ok());
    pub.Send(id, bytes);
  }
  pub.Send("a", "\xff\xff not a PublishMessage");
  ASSERT_TRUE(proto::EncodeStreamEnded({"a", 1, 2, "end of stream"}, &bytes).ok());
  pub.Send("a", bytes);

  std::vector<std::string> lines;
  ASSERT_EQ(script.Finish(&lines), 0);
  ASSERT_EQ(lines.size(), 1u);
  const std::string& summary = lines[0];
  EXPECT_EQ(Field(summary, "event"), "summary");
  EXPECT_EQ(Field(summary, "frames"), "3");
  EXPECT_EQ(Field(summary, "ended"), "1");
  EXPECT_EQ(Field(summary, "errors"), "1");
  EXPECT_NE(summary.find("\"a\":{\"filled\":0,\"first_sequence\":0,\"frames\":2,\"last_sequence\":1"),
            std::string::npos)
      << summary;
}

TEST(PythonSubscriber, BadUsageExitsWithTwo) {
  RequirePython();
  Script script("--count -1 --endpoint tcp://127.0.0.1:1 2>/dev/null");
  ASSERT_TRUE(script.started());
  std::vector<std::string> lines;
  EXPECT_EQ(script.Finish(&lines), 2);
}

}  // namespace
}  // namespace mend::client
