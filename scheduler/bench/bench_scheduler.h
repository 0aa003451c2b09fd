// pianola bench scheduler: lease grants/s for 100..10,000 virtual workers, against raw SQLite commits.
#pragma once

namespace pianola {

int bench_scheduler_main(int argc, char** argv);          // bench_scheduler.cpp
int bench_scheduler_workers_main(int argc, char** argv);  // bench_scheduler.cpp (hidden helper verb)

}  // namespace pianola
