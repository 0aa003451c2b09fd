// The actors' commands: the env's layout, the actor process, evaluation (cli/main.cpp lists them).
#pragma once

#include "common/cli/command.h"

namespace pianola {

Command env_command();    // env_command.cpp: pianola env info
Command actor_command();  // actor_command.cpp: pianola actor
Command eval_command();   // eval_command.cpp: pianola eval

}  // namespace pianola
