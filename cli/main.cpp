// pianola: the front door. One command, git-style subcommands; each component owns its commands and
// this table lists them. Thin: it only finds the subcommand and runs it.
#include <cstdio>
#include <cstring>
#include <vector>

#include "actors/commands/commands.h"
#include "cli/bench_command.h"
#include "collector/commands/commands.h"
#include "common/dataset/commands.h"
#include "common/dataset/record_command.h"
#include "common/process.h"
#include "common/tools/commands.h"
#include "deploy/fleet/commands.h"
#include "scheduler/commands/commands.h"

namespace {

std::vector<pianola::Command> all_commands() {
  return {
      pianola::up_command(),
      pianola::topic_command(),
      pianola::bench_command(),
      pianola::song_command(),
      pianola::env_command(),
      pianola::ckpt_command(),
      pianola::actor_command(),
      pianola::train_command(),
      pianola::eval_command(),
      pianola::scheduler_command(),
      pianola::submit_command(),
      pianola::status_command(),
      pianola::cancel_command(),
      pianola::retry_command(),
      pianola::agent_command(),
      pianola::monitor_command(),
      pianola::plot_command(),
      pianola::collector_command(),
      pianola::dataset_command({pianola::dataset_record_subcommand()}),
  };
}

void usage(const std::vector<pianola::Command>& commands) {
  std::printf("usage: pianola COMMAND [ARGS]   (pianola COMMAND --help for a command's flags)\n\ncommands:\n");
  for (const auto& c : commands) std::printf("  %-10s %s\n", c.name.c_str(), c.summary.c_str());
  std::printf("  %-10s %s\n", "learner", "train a specialist, one clip or jobs by lease (runs pianola-learner)");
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
  // Subcommands that need libtorch live in their own binary, so the rest never loads it.
  if (std::strcmp(argv[1], "learner") == 0) {
    const pianola::Status st = pianola::exec_sibling("pianola-learner", argv);
    std::fprintf(stderr, "pianola: %s\n", st.message().c_str());
    return 1;
  }
  std::fprintf(stderr, "pianola: '%s' is not a pianola command\n", argv[1]);
  usage(commands);
  return 2;
}
