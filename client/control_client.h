// ControlClient: asks mendd for its status and resets streams, over mendd's
// control endpoint (a REP socket; one ControlRequest in, one ControlReply out,
// see proto/mend/v1/mend.proto).
//
//   auto control = mend::client::ControlClient::Connect("tcp://127.0.0.1:5552");
//   auto status = control->Status("");            // every stream
//   if (status.ok()) for (auto& s : status->streams()) print(s.stream_id(), s.frames_out());
//
// A dead or hung daemon never hangs the client: every call waits at most
// ControlClientOptions::timeout for the reply, then returns Unavailable and
// replaces its REQ socket (a REQ socket that sent a request cannot send again
// until it gets a reply, so the socket is closed and a fresh one connects; a
// late reply to the abandoned request is discarded with the old socket).
//
// Errors: Unavailable (no reply in time, socket failure), Corrupt (reply does
// not parse or answers another request), FailedPrecondition (mendd replied
// ok = false: its error text is the message), InvalidArgument (bad stream id
// for Reset, bad options or endpoint).
//
// Thread safety: not thread safe; one call at a time. Movable; a moved-from
// client may only be destroyed or assigned to.
#ifndef MEND_CLIENT_CONTROL_CLIENT_H_
#define MEND_CLIENT_CONTROL_CLIENT_H_

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "client/curve_keys.h"
#include "mend/v1/mend.pb.h"
#include "streaming/status.h"

namespace mend::client {

struct ControlClientOptions {
  // Longest wait for one reply (and for the request to be queued). Default 2 s.
  std::chrono::milliseconds timeout{2000};
  std::string token;  // sent in ControlRequest.token (reserved for access control)
  CurveKeys curve;    // optional encryption; default off

  // OK, or InvalidArgument naming the bad field.
  ::mend::Status Validate() const;
};

class ControlClient {
 public:
  // Creates the socket; connecting is asynchronous (mendd need not be up).
  static Result<ControlClient> Connect(const std::string& endpoint,
                                       const ControlClientOptions& options = {});

  ControlClient(ControlClient&&) noexcept;
  ControlClient& operator=(ControlClient&&) noexcept;
  ~ControlClient();

  // Status of one stream, or of every stream for "". Note: the member is named
  // after the request; inside this class use ::mend::Status for the type.
  Result<mend::v1::StatusReply> Status(std::string_view stream_id = "");
  // Flushes and forgets one stream's state in mendd.
  Result<mend::v1::ResetStreamReply> Reset(std::string_view stream_id);
  // Any request; the reply as received (ok = false is not turned into an error).
  Result<mend::v1::ControlReply> Call(const mend::v1::ControlRequest& request);

  const std::string& endpoint() const;
  // How many times the socket was replaced after a timeout.
  uint64_t socket_resets() const;

 private:
  struct Impl;
  explicit ControlClient(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace mend::client

#endif  // MEND_CLIENT_CONTROL_CLIENT_H_
