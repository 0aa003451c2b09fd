// Fleet orchestration: pipelines and nodes under supervision, and the live view (cli/main.cpp lists them).
#pragma once

#include "common/cli/command.h"

namespace pianola {

Command up_command();       // up_command.cpp: pianola up
Command agent_command();    // agent_command.cpp: pianola agent
Command train_command();    // train_command.cpp: pianola train
Command monitor_command();  // monitor_command.cpp: pianola monitor

}  // namespace pianola
