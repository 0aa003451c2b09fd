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
# Until the scheduler lands (`pianola up`), the main job is one specialist trained by a local fleet:
# a learner and (cores - 1) actors on loopback DDS, on a built-in song (no files needed). Rerunning
# resumes from the checkpoints in build/quickstart.
pianola train --builtin twinkle --steps "${PIANOLA_QUICKSTART_STEPS:-20000}" --out build/quickstart
