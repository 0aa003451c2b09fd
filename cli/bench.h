// The `pianola bench` verbs; each lives in its own file (bench_<verb>.cpp).
#pragma once

namespace pianola {

int bench_transport_main(int argc, char** argv);          // bench_transport.cpp
int bench_transport_peer_main(int argc, char** argv);     // bench_transport.cpp (hidden helper verb)
int bench_env_main(int argc, char** argv);                // bench_env.cpp
int bench_fleet_main(int argc, char** argv);              // bench_fleet.cpp
int bench_scheduler_main(int argc, char** argv);          // bench_scheduler.cpp
int bench_scheduler_workers_main(int argc, char** argv);  // bench_scheduler.cpp (hidden helper verb)
int bench_join_main(int argc, char** argv);               // bench_join.cpp
int bench_join_peer_main(int argc, char** argv);          // bench_join.cpp (hidden helper verb)

}  // namespace pianola
