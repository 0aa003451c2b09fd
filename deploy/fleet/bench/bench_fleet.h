// pianola bench fleet and bench join: whole fleets end to end.
#pragma once

namespace pianola {

int bench_fleet_main(int argc, char** argv);      // bench_fleet.cpp
int bench_join_main(int argc, char** argv);       // bench_join.cpp
int bench_join_peer_main(int argc, char** argv);  // bench_join.cpp (hidden helper verb)

}  // namespace pianola
