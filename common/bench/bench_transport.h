// pianola bench transport: transitions over DDS for every vendor pairing, against ddsperf.
#pragma once

namespace pianola {

int bench_transport_main(int argc, char** argv);       // bench_transport.cpp
int bench_transport_peer_main(int argc, char** argv);  // bench_transport.cpp (hidden helper verb)

}  // namespace pianola
