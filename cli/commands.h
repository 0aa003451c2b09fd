// The commands implemented in cli/ (DDS tools that work against any pianola process).
#pragma once

#include "common/command.h"

namespace pianola {

Command topic_command();
Command bench_command();

}  // namespace pianola
