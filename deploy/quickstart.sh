#!/usr/bin/env bash
# Fresh machine -> pianola built, installed to ./build/install, and its main job run on the embedded
# loopback-only default (nothing leaves the machine).
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh
cmake --preset default
cmake --build --preset default -j "$(nproc)"
cmake --install build/default --prefix build/install
export PATH="$PWD/build/install/bin:$PATH"
# Until the scheduler lands (`pianola up`), the main job is the transport check of the local fleet's
# bus: every vendor pairing on loopback, every sample verified, against ddsperf.
pianola bench transport
