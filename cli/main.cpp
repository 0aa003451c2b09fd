// pianola: one command, git-style subcommands. Thin: it only finds the subcommand and runs it.
#include <cstdio>
#include <cstring>
#include <vector>

#include "cli/commands.h"

namespace {

std::vector<pianola::Command> all_commands() {
  return {
      pianola::topic_command(),
      pianola::bench_command(),
      pianola::song_command(),
      pianola::env_command(),
  };
}

void usage(const std::vector<pianola::Command>& commands) {
  std::printf("usage: pianola COMMAND [ARGS]   (pianola COMMAND --help for a command's flags)\n\ncommands:\n");
  for (const auto& c : commands) std::printf("  %-10s %s\n", c.name.c_str(), c.summary.c_str());
  std::printf("  %-10s %s\n", "version", "print the version");
}

}  // namespace

int main(int argc, char** argv) {
  const auto commands = all_commands();
  if (argc < 2 || std::strcmp(argv[1], "help") == 0 || std::strcmp(argv[1], "--help") == 0) {
    usage(commands);
    return argc < 2 ? 2 : 0;
  }
  if (std::strcmp(argv[1], "version") == 0 || std::strcmp(argv[1], "--version") == 0) {
    std::printf("pianola %s\n", PIANOLA_VERSION);
    return 0;
  }
  for (const auto& c : commands)
    if (c.name == argv[1]) return c.run(argc, argv);
  std::fprintf(stderr, "pianola: '%s' is not a pianola command\n", argv[1]);
  usage(commands);
  return 2;
}
