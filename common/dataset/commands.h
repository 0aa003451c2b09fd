// `pianola dataset VERB`: the RP1M++ dataset's commands (cli/main.cpp lists dataset_command()).
//
// The verbs are a table: inspect and export live here; a room above floor 0 adds its own verb (the
// recorder's `record`, which needs DDS and the collectors) by passing it in at the front door:
//   pianola::dataset_command({pianola::dataset_record_subcommand()})
// so nothing here depends on a higher floor. An unknown verb is a usage error listing the known ones.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "common/cli/command.h"

namespace pianola {

struct DatasetSubcommand {
  std::string name;   // e.g. "inspect"
  std::string usage;  // "inspect FILE|DIR... [--json]" and the help lines, for `pianola dataset --help`
  // argv[0] "pianola", argv[1] "dataset", argv[2] the verb; flags and operands from argv[3].
  // Returns the exit code (0 ok, 1 failure, 2 usage error).
  std::function<int(int argc, char** argv)> run;
};

// The built-in verbs: inspect, export.
std::vector<DatasetSubcommand> dataset_subcommands();

// `pianola dataset`: the built-in verbs followed by `extra`.
Command dataset_command(std::vector<DatasetSubcommand> extra = {});

}  // namespace pianola
