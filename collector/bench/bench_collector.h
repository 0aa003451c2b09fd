// pianola bench collector: a DAgger collector's env steps/s against a plain actor's on the same
// clip, with the same student network, in one process (alternating rounds).
#pragma once

namespace pianola {

int bench_collector_main(int argc, char** argv);  // bench_collector.cpp

}  // namespace pianola
