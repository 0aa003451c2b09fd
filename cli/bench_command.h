// `pianola bench VERB`: the front door's table of benchmarks (bench_command.cpp).
#pragma once

#include "common/cli/command.h"

namespace pianola {

Command bench_command();

}  // namespace pianola
