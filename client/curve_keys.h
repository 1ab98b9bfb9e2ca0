// CurveKeys: optional CurveZMQ encryption and authentication for the client
// sockets (Producer, Subscriber, ControlClient). Empty = plain TCP, which is
// mend's default for a trusted network or loopback.
//
// Keys are Z85 text (40 characters, what `zmq_curve_keypair` and
// GenerateCurveKeyPair() produce). With CURVE on, the client needs the
// server's public key and a key pair of its own; mendd must be configured as a
// CURVE server with the matching secret key (and, to authenticate clients, a
// ZAP handler that knows the client public keys). A mismatched key is not an
// error the client sees: ZeroMQ drops the handshake and the socket behaves as
// if the daemon were down (sends queue, receives time out).
#ifndef MEND_CLIENT_CURVE_KEYS_H_
#define MEND_CLIENT_CURVE_KEYS_H_

#include <string>

#include "streaming/status.h"

namespace mend::client {

struct CurveKeys {
  std::string server_public_key;  // Z85, 40 chars; empty = CURVE off
  std::string client_public_key;  // Z85, 40 chars
  std::string client_secret_key;  // Z85, 40 chars

  bool enabled() const { return !server_public_key.empty(); }
  // OK when all three are empty or all three are 40-character Z85 keys;
  // InvalidArgument naming the bad field otherwise.
  Status Validate() const;
};

struct CurveKeyPair {
  std::string public_key;  // Z85
  std::string secret_key;  // Z85
};

// A fresh key pair. Unavailable if libzmq was built without CURVE support.
Result<CurveKeyPair> GenerateCurveKeyPair();

// Reads a key file as `mend keygen` writes it (OUT.pub or OUT.key): the first
// line that is neither empty nor a "# " comment, a 40-character Z85 key.
// NotFound for a missing file, InvalidArgument naming the file otherwise.
Result<std::string> ReadCurveKeyFile(const std::string& path);

// The keys of a client of a CURVE mendd: the daemon's public key file and
// this client's key pair OUT (OUT.pub, OUT.key, from `mend keygen OUT`).
Result<CurveKeys> LoadCurveKeys(const std::string& server_public_key_file,
                                const std::string& client_key_base);

}  // namespace mend::client

#endif  // MEND_CLIENT_CURVE_KEYS_H_
