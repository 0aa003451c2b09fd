// The commands implemented in cli/ (DDS tools that work against any pianola process).
#pragma once

#include "common/command.h"

namespace pianola {

Command topic_command();
Command bench_command();
Command song_command();   // song_command.cpp: pianola song inspect
Command env_command();    // env_command.cpp: pianola env info
Command ckpt_command();   // ckpt_command.cpp: pianola ckpt list | pull | serve
Command actor_command();  // actor_command.cpp: pianola actor
Command train_command();  // train_command.cpp: pianola train
Command eval_command();   // eval_command.cpp: pianola eval
Command scheduler_command();  // scheduler_command.cpp: pianola scheduler
Command submit_command();     // submit_command.cpp: pianola submit
Command status_command();     // status_command.cpp: pianola status
Command cancel_command();     // status_command.cpp: pianola cancel
Command retry_command();      // status_command.cpp: pianola retry
Command up_command();         // up_command.cpp: pianola up
Command agent_command();      // agent_command.cpp: pianola agent
Command monitor_command();    // monitor_command.cpp: pianola monitor

}  // namespace pianola
