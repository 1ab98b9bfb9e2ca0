// Sends a stream description with the installed client library and reads it
// back through a PULL socket bound here, decoding it with the installed codec.
// Exit status 0 and "consumer: ok ..." on success.
#include <cstdio>
#include <string>

#include <zmq.h>

#include "client/producer.h"
#include "proto/codec.h"
#include "streaming/motion.h"

int main() {
  void* context = zmq_ctx_new();
  void* pull = zmq_socket(context, ZMQ_PULL);
  if (zmq_bind(pull, "tcp://127.0.0.1:*") != 0) {
    std::fprintf(stderr, "consumer: bind: %s\n", zmq_strerror(zmq_errno()));
    return 1;
  }
  char endpoint[256];
  size_t endpoint_size = sizeof endpoint;
  zmq_getsockopt(pull, ZMQ_LAST_ENDPOINT, endpoint, &endpoint_size);

  mend::streaming::StreamInfo info;
  info.stream_id = "consumer";
  info.labels = {"LFHD", "RFHD", "C7"};
  info.rate_hz = 120.0;
  info.source = "install consumer";
  {
    mend::client::ProducerOptions options;
    options.linger_ms = 10000;  // a loaded machine may take more than the default 1 s to connect
    auto producer = mend::client::Producer::Connect(endpoint, options);
    if (!producer.ok()) {
      std::fprintf(stderr, "consumer: %s\n", producer.status().ToString().c_str());
      return 1;
    }
    auto sent = producer->SendDescription(info, 1);
    if (!sent.ok() || !sent->has_value()) {
      std::fprintf(stderr, "consumer: send failed\n");
      return 1;
    }
  }  // the producer lingers until the description has left

  int timeout_ms = 10000;
  zmq_setsockopt(pull, ZMQ_RCVTIMEO, &timeout_ms, sizeof timeout_ms);
  char buffer[4096];
  const int n = zmq_recv(pull, buffer, sizeof buffer, 0);
  if (n < 0) {
    std::fprintf(stderr, "consumer: nothing received: %s\n", zmq_strerror(zmq_errno()));
    return 1;
  }
  auto decoded = mend::proto::DecodeIngest(buffer, static_cast<size_t>(n));
  if (!decoded.ok()) {
    std::fprintf(stderr, "consumer: %s\n", decoded.status().ToString().c_str());
    return 1;
  }
  const auto& d = std::get<mend::proto::Description>(*decoded);
  std::printf("consumer: ok, stream '%s' with %d markers via %s\n", d.info.stream_id.c_str(),
              d.info.marker_count(), endpoint);
  zmq_close(pull);
  zmq_ctx_term(context);
  return d.info.marker_count() == 3 ? 0 : 1;
}
