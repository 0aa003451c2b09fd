// The scheduler's commands: the daemon and its operator commands (cli/main.cpp lists them).
#pragma once

#include "common/cli/command.h"

namespace pianola {

Command scheduler_command();  // scheduler_command.cpp: pianola scheduler
Command submit_command();     // submit_command.cpp: pianola submit
Command status_command();     // status_command.cpp: pianola status
Command cancel_command();     // status_command.cpp: pianola cancel
Command retry_command();      // status_command.cpp: pianola retry

}  // namespace pianola
