// The collector room's subcommands of `pianola` (cli/main.cpp lists them).
#pragma once

#include "common/cli/command.h"

namespace pianola {

Command collector_command();  // collector_command.cpp: pianola collector

}  // namespace pianola
