// pianola-learner: the subcommands that need libtorch (`pianola learner`, `pianola bench learner`).
// `pianola` execs this binary for them, so actors and tools never load libtorch.
#include <cstdio>
#include <string>

#include "learner/bench/bench_learner.h"
#include "learner/commands/commands.h"

int main(int argc, char** argv) {
  const std::string cmd = argc >= 2 ? argv[1] : "";
  if (cmd == "learner") return pianola::learner_command_main(argc, argv);
  if (cmd == "bench" && argc >= 3 && std::string(argv[2]) == "learner")
    return pianola::learner::bench_learner_main(argc, argv);
  std::fprintf(stderr, "usage: pianola-learner learner ... | bench learner ...  (normally run through `pianola`)\n");
  return 2;
}
