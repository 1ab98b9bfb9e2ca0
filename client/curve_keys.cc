#include "client/curve_keys.h"

#include <cerrno>
#include <cstring>
#include <fstream>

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

Result<std::string> ReadCurveKeyFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::NotFound("cannot open key file '" + path + "'");
  std::string line;
  while (std::getline(in, line)) {
    const size_t b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos) continue;
    const std::string t = line.substr(b);
    if (t == "#" || t.rfind("# ", 0) == 0) continue;
    const std::string key = t.substr(0, t.find_first_of(" \t\r"));
    if (!IsZ85(key))
      return Status::InvalidArgument("key file '" + path + "': not a 40-character Z85 key");
    return key;
  }
  return Status::InvalidArgument("key file '" + path + "' holds no key");
}

Result<CurveKeys> LoadCurveKeys(const std::string& server_public_key_file,
                                const std::string& client_key_base) {
  CurveKeys keys;
  auto server = ReadCurveKeyFile(server_public_key_file);
  if (!server.ok()) return server.status();
  auto pub = ReadCurveKeyFile(client_key_base + ".pub");
  if (!pub.ok()) return pub.status();
  auto sec = ReadCurveKeyFile(client_key_base + ".key");
  if (!sec.ok()) return sec.status();
  keys.server_public_key = *server;
  keys.client_public_key = *pub;
  keys.client_secret_key = *sec;
  return keys;
}

}  // namespace mend::client
