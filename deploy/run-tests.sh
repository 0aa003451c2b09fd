#!/usr/bin/env bash
# Fresh machine -> tests passed: installs the Debian packages, builds with the CI preset (warnings are
# errors) and runs the whole suite over real loopback DDS.
set -euo pipefail
cd "$(dirname "$0")/.."
bash deploy/install-deps.sh
cmake --preset ci
cmake --build --preset ci -j "$(nproc)"
ctest --preset ci
