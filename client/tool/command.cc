#include "client/tool/command.h"

#include <algorithm>
#include <cerrno>
#include <cstdlib>

namespace mend::tool {

Args::Args(std::string command, const std::vector<std::string>& argv,
           const std::vector<std::string>& boolean_flags)
    : command_(std::move(command)) {
  auto is_boolean = [&](const std::string& n) {
    return std::find(boolean_flags.begin(), boolean_flags.end(), n) != boolean_flags.end() ||
           n == "help";
  };
  for (size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a.size() > 2 && a.rfind("--", 0) == 0) {
      std::string body = a.substr(2);
      auto eq = body.find('=');
      if (eq != std::string::npos) {
        flags_[body.substr(0, eq)] = body.substr(eq + 1);
      } else if (!is_boolean(body) && i + 1 < argv.size() && argv[i + 1].rfind("--", 0) != 0) {
        flags_[body] = argv[++i];
      } else {
        flags_[body] = "";
      }
    } else {
      positional_.push_back(a);
    }
  }
}

std::optional<std::string> Args::Get(const std::string& flag) const {
  auto it = flags_.find(flag);
  if (it == flags_.end()) return std::nullopt;
  return it->second;
}

std::string Args::GetOr(const std::string& flag, const std::string& fallback) const {
  auto v = Get(flag);
  return v ? *v : fallback;
}

double Args::GetDouble(const std::string& flag, double fallback, std::string* error) const {
  auto v = Get(flag);
  if (!v) return fallback;
  char* end = nullptr;
  errno = 0;
  double d = std::strtod(v->c_str(), &end);
  if (v->empty() || *end != '\0' || errno != 0) {
    if (error) *error = "--" + flag + ": '" + *v + "' is not a number";
    return fallback;
  }
  return d;
}

long long Args::GetInt(const std::string& flag, long long fallback, std::string* error) const {
  auto v = Get(flag);
  if (!v) return fallback;
  char* end = nullptr;
  errno = 0;
  long long d = std::strtoll(v->c_str(), &end, 10);
  if (v->empty() || *end != '\0' || errno != 0) {
    if (error) *error = "--" + flag + ": '" + *v + "' is not an integer";
    return fallback;
  }
  return d;
}

std::vector<std::string> Args::Unknown(const std::vector<std::string>& known) const {
  std::vector<std::string> out;
  for (const auto& [k, v] : flags_) {
    if (k == "help") continue;
    if (std::find(known.begin(), known.end(), k) == known.end()) out.push_back("--" + k);
  }
  return out;
}

std::map<std::string, Command>& CommandRegistry() {
  static std::map<std::string, Command> registry;
  return registry;
}

CommandRegistrar::CommandRegistrar(const char* name, const char* summary, CommandFn fn,
                                   std::vector<std::string> boolean_flags) {
  CommandRegistry()[name] = Command{name, summary, fn, std::move(boolean_flags)};
}

}  // namespace mend::tool
