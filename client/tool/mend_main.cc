// mend: the command-line tool. `mend <command> [args]`; `mend help` lists them.
#include <cstdio>
#include <string>
#include <vector>

#include "client/tool/command.h"

int main(int argc, char** argv) {
  auto& registry = mend::tool::CommandRegistry();
  auto usage = [&](FILE* out) {
    std::fprintf(out, "usage: mend <command> [arguments]\n\ncommands:\n");
    for (const auto& [name, cmd] : registry)
      std::fprintf(out, "  %-8s %s\n", name.c_str(), cmd.summary.c_str());
    std::fprintf(out, "\n`mend <command> --help` describes one command.\n");
  };
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  const std::string name = argv[1];
  if (name == "help" || name == "--help" || name == "-h") {
    usage(stdout);
    return 0;
  }
  auto it = registry.find(name);
  if (it == registry.end()) {
    std::fprintf(stderr, "mend: unknown command '%s'\n\n", name.c_str());
    usage(stderr);
    return 2;
  }
  std::vector<std::string> rest(argv + 2, argv + argc);
  mend::tool::Args args(name, rest, it->second.boolean_flags);
  return it->second.run(args);
}
