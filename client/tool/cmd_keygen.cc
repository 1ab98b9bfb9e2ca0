// `mend keygen OUT`: a CURVE key pair for mendd or a client, as key files
// (OUT.pub, mode 0644, and OUT.key, mode 0600; format in docs/daemon.md).
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include "client/curve_keys.h"
#include "client/tool/command.h"

namespace mend::tool {
namespace {

const char* kUsage =
    "usage: mend keygen OUT [--force]\n"
    "\n"
    "Makes a CURVE key pair (Z85 text, as zmq_curve_keypair) and writes the public key to\n"
    "OUT.pub (mode 0644) and the secret key to OUT.key (mode 0600). For the daemon:\n"
    "mendd --curve-secret-key OUT.key; give clients OUT.pub. For a client: put its OUT.pub\n"
    "in mendd's --curve-clients list (or --control-admin-keys to let it reset streams).\n"
    "\n"
    "  --force   overwrite existing files (default: refuse)\n";

int Fail(const std::string& message, int code = 1) {
  std::fprintf(stderr, "mend keygen: %s\n", message.c_str());
  return code;
}

// Writes `text` to a new file with exactly `mode` (the umask does not apply).
bool WriteKeyFile(const std::string& path, const std::string& text, mode_t mode, bool force,
                  std::string* error) {
  const int flags = O_WRONLY | O_CREAT | O_CLOEXEC | (force ? O_TRUNC : O_EXCL);
  const int fd = ::open(path.c_str(), flags, mode);
  if (fd < 0) {
    *error = "cannot create '" + path + "': " + std::strerror(errno) +
             (errno == EEXIST ? " (use --force to overwrite)" : "");
    return false;
  }
  bool ok = ::fchmod(fd, mode) == 0;
  size_t done = 0;
  while (ok && done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    ok = n > 0;
    if (ok) done += static_cast<size_t>(n);
  }
  ok = ::fsync(fd) == 0 && ok;
  ok = ::close(fd) == 0 && ok;
  if (!ok) *error = "cannot write '" + path + "': " + std::strerror(errno);
  return ok;
}

int RunKeygen(const Args& args) {
  if (args.Has("help")) {
    std::fputs(kUsage, stdout);
    return 0;
  }
  const auto unknown = args.Unknown({"force"});
  if (!unknown.empty()) return Fail("unknown flag " + unknown[0] + "\n\n" + kUsage, 2);
  if (args.positional().size() != 1) return Fail(std::string("one OUT name is needed\n\n") + kUsage, 2);
  const std::string out = args.positional()[0];
  auto pair = client::GenerateCurveKeyPair();
  if (!pair.ok()) return Fail(pair.status().ToString());
  const bool force = args.Has("force");
  std::string error;
  // The secret first: if it cannot be written, no public key without its secret is left.
  if (!WriteKeyFile(out + ".key", "# mend CURVE secret key: keep it private\n" + pair->secret_key + "\n",
                    0600, force, &error))
    return Fail(error);
  if (!WriteKeyFile(out + ".pub", pair->public_key + "\n", 0644, force, &error)) {
    ::unlink((out + ".key").c_str());
    return Fail(error);
  }
  std::printf("%s.pub %s\n%s.key (secret, mode 0600)\n", out.c_str(), pair->public_key.c_str(),
              out.c_str());
  return 0;
}

}  // namespace

MEND_COMMAND(keygen, "make a CURVE key pair (OUT.pub, OUT.key) for mendd or a client", RunKeygen,
             "force");

}  // namespace mend::tool
