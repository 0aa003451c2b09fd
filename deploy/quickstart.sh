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
# The main job: the whole pipeline on this machine (`pianola up`) -- the scheduler, a checkpoint store,
# a learner and (cores - 1) actors on loopback DDS, training one specialist per clip of the built-in
# songs (generated in code, no files needed), with live progress. Ctrl-C stops cleanly; rerunning
# resumes from the database and checkpoints in build/quickstart.
pianola up --out build/quickstart --steps "${PIANOLA_QUICKSTART_STEPS:-10000}"
