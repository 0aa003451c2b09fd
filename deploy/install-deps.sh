#!/usr/bin/env bash
# Installs every Debian 12 package that pianola's build, tests and main job need.
# Safe to run again; needs root (or sudo). Nothing is downloaded outside apt.
set -euo pipefail

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config clang-format git
  # DDS: Cyclone (C API + idlc + ddsperf) and Fast DDS 2.9 (+ fastddsgen, which needs Java)
  cyclonedds-dev cyclonedds-tools libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools
  default-jre-headless
  # simulation and numerics
  libmujoco-dev libqhull-dev libeigen3-dev libsundials-dev
  # learners: libtorch 1.13 and a fast BLAS (the reference BLAS is ~300x slower)
  libtorch-dev libopenblas0-openmp
  # scheduler
  libsqlite3-dev sqlite3
  # SHA-256 for checkpoints (libcrypto; DDS Security needs it too)
  libssl-dev
  # reading JSON (status bodies)
  nlohmann-json3-dev
  # the RP1M++ dataset format (common/dataset)
  libhdf5-dev
  # tests (hdf5-tools: h5dump for looking at shards; python3-h5py: the export interop test)
  libgtest-dev libgmock-dev python3-scipy python3-mido python3-numpy iproute2 procps hdf5-tools python3-h5py
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# Debian's libtorch calls whatever libblas.so.3 is selected: make it OpenBLAS (OpenMP flavour).
blas=$(update-alternatives --list libblas.so.3-x86_64-linux-gnu 2>/dev/null | grep openblas-openmp | head -n1 || true)
if [ -n "$blas" ]; then
  $SUDO update-alternatives --set libblas.so.3-x86_64-linux-gnu "$blas" >/dev/null
fi
lapack=$(update-alternatives --list liblapack.so.3-x86_64-linux-gnu 2>/dev/null | grep openblas-openmp | head -n1 || true)
if [ -n "$lapack" ]; then
  $SUDO update-alternatives --set liblapack.so.3-x86_64-linux-gnu "$lapack" >/dev/null
fi
echo "pianola: dependencies installed"
