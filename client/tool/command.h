// Subcommands of the `mend` tool register themselves here: a file
// client/tool/cmd_<name>.cc defines `int Run<Name>(const Args&)` and adds
//   MEND_COMMAND(name, "one-line summary", RunName, "json", "verbose");
// where the trailing strings (optional) name the flags that take no value.
// The main program dispatches `mend <name> ...` to it. A subcommand returns the
// process exit code: 0 success, 1 failure at run time, 2 bad usage.
#ifndef MEND_CLIENT_TOOL_COMMAND_H_
#define MEND_CLIENT_TOOL_COMMAND_H_

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace mend::tool {

// Parsed command line of one subcommand: positional arguments and --flags.
// "--name value" and "--name=value" both work; a flag given without a value
// (followed by another flag or nothing) has the value "".
class Args {
 public:
  // `boolean_flags` never take the next word as their value.
  Args(std::string command, const std::vector<std::string>& argv,
       const std::vector<std::string>& boolean_flags = {});
  const std::string& command() const { return command_; }
  const std::vector<std::string>& positional() const { return positional_; }
  bool Has(const std::string& flag) const { return flags_.count(flag) > 0; }
  std::optional<std::string> Get(const std::string& flag) const;
  std::string GetOr(const std::string& flag, const std::string& fallback) const;
  // Parses a number; on a malformed value sets *error and returns fallback.
  double GetDouble(const std::string& flag, double fallback, std::string* error) const;
  long long GetInt(const std::string& flag, long long fallback, std::string* error) const;
  // Flags given that are not in `known`: for "unknown flag" errors.
  std::vector<std::string> Unknown(const std::vector<std::string>& known) const;

 private:
  std::string command_;
  std::vector<std::string> positional_;
  std::map<std::string, std::string> flags_;
};

using CommandFn = int (*)(const Args&);
struct Command {
  std::string name;
  std::string summary;
  CommandFn run;
  std::vector<std::string> boolean_flags;
};

std::map<std::string, Command>& CommandRegistry();
struct CommandRegistrar {
  CommandRegistrar(const char* name, const char* summary, CommandFn fn,
                   std::vector<std::string> boolean_flags = {});
};

}  // namespace mend::tool

#define MEND_COMMAND(name, summary, fn, ...) \
  static ::mend::tool::CommandRegistrar mend_command_registrar_##name( \
      #name, summary, fn, std::vector<std::string>{__VA_ARGS__})

#endif  // MEND_CLIENT_TOOL_COMMAND_H_
