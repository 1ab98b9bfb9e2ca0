#include "server/curve_key_file.h"

#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include <zmq.h>

namespace mend::server {
namespace {

std::string ModeText(mode_t mode) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "%04o", static_cast<unsigned>(mode & 07777));
  return buf;
}

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const size_t e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

bool IsComment(const std::string& trimmed) {
  return trimmed.empty() || trimmed == "#" || trimmed.rfind("# ", 0) == 0 ||
         trimmed.rfind("#\t", 0) == 0;
}

Result<struct stat> Stat(const std::string& path, const std::string& setting) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    const int err = errno;
    if (err == ENOENT) return Status::NotFound(setting + ": '" + path + "' does not exist");
    return Status::InvalidArgument(setting + ": cannot read '" + path + "': " + std::strerror(err));
  }
  return st;
}

Status RefuseGroupOrOtherWrite(const std::string& path, const struct stat& st,
                               const std::string& setting) {
  if ((st.st_mode & (S_IWGRP | S_IWOTH)) == 0) return Status::Ok();
  return Status::InvalidArgument(setting + ": '" + path + "' has mode " + ModeText(st.st_mode) +
                                 "; a key list writable by group or others would let them add "
                                 "keys (chmod go-w '" + path + "')");
}

// The keys of one file: the first word of every line that is not a comment.
Status ReadKeys(const std::string& path, const std::string& setting, std::vector<std::string>* keys) {
  std::ifstream in(path);
  if (!in) return Status::InvalidArgument(setting + ": cannot open '" + path + "'");
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const std::string t = Trim(line);
    if (IsComment(t)) continue;
    const std::string key = t.substr(0, t.find_first_of(" \t"));
    if (!IsZ85Key(key))
      return Status::InvalidArgument(setting + ": " + path + ":" + std::to_string(number) +
                                     ": not a 40-character Z85 key (got " +
                                     std::to_string(key.size()) + " characters)");
    keys->push_back(key);
  }
  return Status::Ok();
}

}  // namespace

bool IsZ85Key(const std::string& key) {
  static constexpr char kAlphabet[] =
      "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.-:+=^!/*?&<>()[]{}@%$#";
  if (key.size() != 40) return false;
  return std::all_of(key.begin(), key.end(),
                     [](char c) { return c != '\0' && std::strchr(kAlphabet, c) != nullptr; });
}

Result<CurveServerKey> LoadCurveSecretKeyFile(const std::string& path, const std::string& setting) {
  auto st = Stat(path, setting);
  if (!st.ok()) return st.status();
  if (!S_ISREG(st->st_mode))
    return Status::InvalidArgument(setting + ": '" + path + "' is not a regular file");
  if ((st->st_mode & (S_IRWXG | S_IRWXO)) != 0)
    return Status::InvalidArgument(setting + ": secret key file '" + path + "' has mode " +
                                   ModeText(st->st_mode) +
                                   "; it must not be accessible by group or others (chmod 600 '" +
                                   path + "')");
  std::vector<std::string> keys;
  if (Status s = ReadKeys(path, setting, &keys); !s.ok()) return s;
  if (keys.size() != 1)
    return Status::InvalidArgument(setting + ": '" + path + "' must hold exactly one secret key (has " +
                                   std::to_string(keys.size()) + ")");
  CurveServerKey out;
  out.secret_key = keys[0];
  char public_key[41] = {};
  if (zmq_curve_public(public_key, out.secret_key.c_str()) != 0)
    return Status::InvalidArgument(setting + ": cannot derive the public key from '" + path +
                                   "': " + zmq_strerror(errno) + " (libzmq without CURVE?)");
  out.public_key = public_key;
  return out;
}

Result<std::set<std::string>> LoadCurvePublicKeys(const std::string& path, const std::string& setting) {
  auto st = Stat(path, setting);
  if (!st.ok()) return st.status();
  if (Status s = RefuseGroupOrOtherWrite(path, *st, setting); !s.ok()) return s;
  std::vector<std::string> keys;
  if (S_ISDIR(st->st_mode)) {
    DIR* dir = ::opendir(path.c_str());
    if (dir == nullptr)
      return Status::InvalidArgument(setting + ": cannot list '" + path + "': " + std::strerror(errno));
    std::vector<std::string> files;
    while (const dirent* e = ::readdir(dir)) {
      const std::string name = e->d_name;
      if (name.size() > 4 && name.compare(name.size() - 4, 4, ".pub") == 0) files.push_back(name);
    }
    ::closedir(dir);
    std::sort(files.begin(), files.end());
    for (const std::string& name : files) {
      const std::string file = path + "/" + name;
      auto fst = Stat(file, setting);
      if (!fst.ok()) return fst.status();
      if (!S_ISREG(fst->st_mode)) continue;
      if (Status s = RefuseGroupOrOtherWrite(file, *fst, setting); !s.ok()) return s;
      if (Status s = ReadKeys(file, setting, &keys); !s.ok()) return s;
    }
  } else if (S_ISREG(st->st_mode)) {
    if (Status s = ReadKeys(path, setting, &keys); !s.ok()) return s;
  } else {
    return Status::InvalidArgument(setting + ": '" + path + "' is neither a file nor a directory");
  }
  if (keys.empty())
    return Status::InvalidArgument(setting + ": '" + path + "' holds no public key" +
                                   (S_ISDIR(st->st_mode) ? " (no *.pub file)" : ""));
  return std::set<std::string>(keys.begin(), keys.end());
}

Result<CurveSecurity> LoadCurveSecurity(const DaemonConfig& config) {
  if (!config.curve_enabled())
    return Status::FailedPrecondition("LoadCurveSecurity: curve-secret-key is not set");
  CurveSecurity out;
  auto server = LoadCurveSecretKeyFile(config.curve_secret_key_file, "curve-secret-key");
  if (!server.ok()) return server.status();
  out.server = std::move(*server);
  auto clients = LoadCurvePublicKeys(config.curve_clients, "curve-clients");
  if (!clients.ok()) return clients.status();
  out.clients = std::move(*clients);
  if (!config.control_admin_keys.empty()) {
    auto admins = LoadCurvePublicKeys(config.control_admin_keys, "control-admin-keys");
    if (!admins.ok()) return admins.status();
    out.admins = std::move(*admins);
  }
  return out;
}

}  // namespace mend::server
