// The `pianola bench` verbs; each lives in its own file (bench_<verb>.cpp).
#pragma once

namespace pianola {

int bench_transport_main(int argc, char** argv);       // bench_transport.cpp
int bench_transport_peer_main(int argc, char** argv);  // bench_transport.cpp (hidden helper verb)
int bench_env_main(int argc, char** argv);             // bench_env.cpp

}  // namespace pianola
