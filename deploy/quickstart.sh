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
# By default one song, middle_c (one note held for a second): a job that learns to play within minutes
# here and stops at eval F1 0.8. PIANOLA_QUICKSTART_SONGS=all (or a list) trains more of the
# built-in set (each job up to 250k env steps: about half an hour of a core per job).
songs="${PIANOLA_QUICKSTART_SONGS:-middle_c}"
if [[ "$songs" == all ]]; then
  pianola up --out build/quickstart
else
  pianola up --out build/quickstart --songs "$songs"
fi
