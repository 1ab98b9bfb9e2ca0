#include "client/curve_keys.h"

#include <cerrno>
#include <cstring>

#include <zmq.h>

namespace mend::client {
namespace {

constexpr size_t kZ85KeyChars = 40;

bool IsZ85(const std::string& key) {
  static constexpr char kAlphabet[] =
      "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.-:+=^!/*?&<>()[]{}@%$#";
  if (key.size() != kZ85KeyChars) return false;
  for (char c : key) {
    if (std::strchr(kAlphabet, c) == nullptr || c == '\0') return false;
  }
  return true;
}

}  // namespace

Status CurveKeys::Validate() const {
  if (server_public_key.empty() && client_public_key.empty() && client_secret_key.empty()) {
    return Status::Ok();
  }
  const std::pair<const char*, const std::string*> fields[] = {
      {"server_public_key", &server_public_key},
      {"client_public_key", &client_public_key},
      {"client_secret_key", &client_secret_key}};
  for (const auto& [name, key] : fields) {
    if (!IsZ85(*key)) {
      return Status::InvalidArgument(std::string("CurveKeys.") + name +
                                     " must be a 40-character Z85 key (got " +
                                     std::to_string(key->size()) +
                                     " characters); set all three keys or none");
    }
  }
  return Status::Ok();
}

Result<CurveKeyPair> GenerateCurveKeyPair() {
  char public_key[41] = {};
  char secret_key[41] = {};
  if (zmq_curve_keypair(public_key, secret_key) != 0) {
    return Status::Unavailable(std::string("cannot generate a CURVE key pair: ") +
                               zmq_strerror(errno) + " (libzmq built without CURVE?)");
  }
  return CurveKeyPair{public_key, secret_key};
}

}  // namespace mend::client
