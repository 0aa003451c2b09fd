// The `pianola` command's subcommands, git-style. Each component folder offers a function returning
// its commands; cli/main.cpp concatenates those lists (STYLE.md, point 3: explicit registries).
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace pianola {

struct Command {
  std::string name;     // e.g. "topic"
  std::string summary;  // one line for `pianola help`
  // argv[0] is "pianola", argv[1] the command name; returns the process exit code
  // (0 ok, 1 failure, 2 usage error).
  std::function<int(int argc, char** argv)> run;
};

}  // namespace pianola
