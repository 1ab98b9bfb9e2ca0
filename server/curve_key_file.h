// CURVE key files for mendd: the server's secret key and the allowlists of
// client public keys.
//
// Format (what `mend keygen OUT` writes): a key is the 40-character Z85 text
// of zmq_curve_keypair. A key file holds one key on one line; lines that are
// empty or start with "# " (or are just "#") are comments (a Z85 key never
// holds a space, so a key that starts with '#' is still a key). OUT.key holds
// the secret key, OUT.pub the public key. An allowlist is either a file with
// one public key per line (`cat *.pub > clients.txt`; text after the key on
// the same line is a label and ignored) or a directory whose `*.pub` files
// each hold one key (other files are ignored).
//
// Permissions are checked when loading: a secret key file readable or writable
// by group or others is refused with a message naming the file and its mode;
// an allowlist file or directory (and each *.pub in it) writable by group or
// others is refused too (whoever can write it can let themselves in).
//
// Errors are InvalidArgument (bad permissions or content, naming the file and
// line) or NotFound (missing file); mendd treats both as a bad configuration
// (exit code 2).
//
// Thread safety: plain functions; no state.
#ifndef MEND_SERVER_CURVE_KEY_FILE_H_
#define MEND_SERVER_CURVE_KEY_FILE_H_

#include <set>
#include <string>

#include "server/config.h"
#include "streaming/status.h"

namespace mend::server {

struct CurveServerKey {
  std::string public_key;  // Z85, 40 chars (derived from the secret key)
  std::string secret_key;  // Z85, 40 chars
};

// True for a 40-character string of the Z85 alphabet.
bool IsZ85Key(const std::string& key);

// Reads a secret key file (mode must deny group and others, e.g. 0600) and
// derives its public key. `setting` names the option in messages.
Result<CurveServerKey> LoadCurveSecretKeyFile(const std::string& path, const std::string& setting);

// Reads an allowlist: a key file or a directory of *.pub files (see above).
// An allowlist with no key is refused (it would lock every client out).
Result<std::set<std::string>> LoadCurvePublicKeys(const std::string& path, const std::string& setting);

// Every key mendd's CURVE setup needs, from DaemonConfig's key settings.
struct CurveSecurity {
  CurveServerKey server;
  std::set<std::string> clients;  // accepted on every socket
  std::set<std::string> admins;   // accepted on control; may reset streams
};

// Loads curve-secret-key, curve-clients and control-admin-keys (if set).
// FailedPrecondition when !config.curve_enabled().
Result<CurveSecurity> LoadCurveSecurity(const DaemonConfig& config);

}  // namespace mend::server

#endif  // MEND_SERVER_CURVE_KEY_FILE_H_
