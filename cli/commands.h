// The commands implemented in cli/ (DDS tools that work against any pianola process).
#pragma once

#include "common/command.h"

namespace pianola {

Command topic_command();
Command bench_command();
Command song_command();  // song_command.cpp: pianola song inspect
Command env_command();   // env_command.cpp: pianola env info

}  // namespace pianola
