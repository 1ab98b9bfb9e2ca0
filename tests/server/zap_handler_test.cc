// ZapHandler with real CURVE sockets on loopback TCP (one context, like mendd).
#include "server/zap_handler.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include <zmq.h>

namespace mend::server {
namespace {

using namespace std::chrono_literals;

struct Pair {
  std::string public_key, secret_key;
};

Pair NewPair() {
  char pub[41] = {}, sec[41] = {};
  EXPECT_EQ(zmq_curve_keypair(pub, sec), 0);
  return {pub, sec};
}

template <typename Pred>
bool Eventually(Pred pred, std::chrono::milliseconds timeout = 10s) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!pred()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

class ZapHandlerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ZapHandler::Options options;
    options.allowed["ingest"] = {allowed_.public_key};
    zap_ = std::make_unique<ZapHandler>(context_, options);
    server_.set(zmq::sockopt::curve_server, true);
    server_.set(zmq::sockopt::curve_secretkey, server_key_.secret_key);
    server_.set(zmq::sockopt::zap_domain, "ingest");
    server_.set(zmq::sockopt::linger, 0);
    ASSERT_TRUE(zap_->Monitor(server_, "ingest").ok());
    ASSERT_TRUE(zap_->Start().ok());
    server_.bind("tcp://127.0.0.1:*");
    endpoint_ = server_.get(zmq::sockopt::last_endpoint);
  }
  void TearDown() override {
    server_.close();
    zap_->Stop();
  }

  zmq::socket_t Client(const Pair* keys) {
    zmq::socket_t s(client_context_, zmq::socket_type::push);
    s.set(zmq::sockopt::linger, 0);
    if (keys) {
      s.set(zmq::sockopt::curve_serverkey, server_key_.public_key);
      s.set(zmq::sockopt::curve_publickey, keys->public_key);
      s.set(zmq::sockopt::curve_secretkey, keys->secret_key);
    }
    s.connect(endpoint_);
    return s;
  }

  // The next message on the server, or "" if none arrives within `wait`.
  std::string Receive(std::chrono::milliseconds wait, std::string* user_id = nullptr) {
    zmq::pollitem_t items[] = {{server_.handle(), 0, ZMQ_POLLIN, 0}};
    zmq::poll(items, 1, wait);
    zmq::message_t m;
    if (!(items[0].revents & ZMQ_POLLIN) || !server_.recv(m, zmq::recv_flags::dontwait)) return "";
    if (user_id) {
      const char* u = zmq_msg_gets(m.handle(), "User-Id");
      *user_id = u ? u : "";
    }
    return m.to_string();
  }

  Pair server_key_ = NewPair();
  Pair allowed_ = NewPair();
  zmq::context_t context_{1};
  zmq::context_t client_context_{1};
  std::unique_ptr<ZapHandler> zap_;
  zmq::socket_t server_{context_, zmq::socket_type::pull};
  std::string endpoint_;
};

TEST_F(ZapHandlerTest, AllowlistedKeyGetsThroughWithItsKeyAsUserId) {
  zmq::socket_t client = Client(&allowed_);
  client.send(zmq::str_buffer("hello"), zmq::send_flags::none);
  std::string user_id;
  EXPECT_EQ(Receive(10s, &user_id), "hello");
  EXPECT_EQ(user_id, allowed_.public_key);
  EXPECT_EQ(zap_->counts("ingest").accepted, 1u);
  EXPECT_EQ(zap_->counts("ingest").refused, 0u);
}

TEST_F(ZapHandlerTest, UnknownKeyIsRefusedAndCountedWhileTheAllowedOneWorks) {
  const Pair stranger = NewPair();
  zmq::socket_t bad = Client(&stranger);
  bad.send(zmq::str_buffer("intruder"), zmq::send_flags::dontwait);
  ASSERT_TRUE(Eventually([&] { return zap_->counts("ingest").refused >= 1; }));
  zmq::socket_t good = Client(&allowed_);
  good.send(zmq::str_buffer("hello"), zmq::send_flags::none);
  EXPECT_EQ(Receive(10s), "hello");
  // The refused peer's message never arrives, however long it retries.
  EXPECT_EQ(Receive(300ms), "");
  EXPECT_EQ(zap_->counts("ingest").accepted, 1u);
}

TEST_F(ZapHandlerTest, PlainClientFailsTheHandshakeAndIsCounted) {
  zmq::socket_t plain = Client(nullptr);
  plain.send(zmq::str_buffer("plain"), zmq::send_flags::dontwait);
  ASSERT_TRUE(Eventually([&] { return zap_->counts("ingest").failed >= 1; }));
  EXPECT_EQ(Receive(300ms), "");
  EXPECT_EQ(zap_->counts("ingest").accepted, 0u);
}

TEST_F(ZapHandlerTest, ClientWithTheWrongServerKeyGetsNothingThrough) {
  zmq::socket_t s(client_context_, zmq::socket_type::push);
  s.set(zmq::sockopt::linger, 0);
  s.set(zmq::sockopt::curve_serverkey, NewPair().public_key);  // not the daemon's
  s.set(zmq::sockopt::curve_publickey, allowed_.public_key);
  s.set(zmq::sockopt::curve_secretkey, allowed_.secret_key);
  s.connect(endpoint_);
  s.send(zmq::str_buffer("wrong server"), zmq::send_flags::dontwait);
  ASSERT_TRUE(Eventually([&] { return zap_->counts("ingest").failed >= 1; }));
  EXPECT_EQ(Receive(300ms), "");
}

TEST(ZapHandler, UnknownDomainCannotBeMonitored) {
  zmq::context_t context(1);
  ZapHandler zap(context, {});
  zmq::socket_t s(context, zmq::socket_type::pull);
  EXPECT_FALSE(zap.Monitor(s, "ingest").ok());
  EXPECT_TRUE(zap.domains().empty());
}

}  // namespace
}  // namespace mend::server
