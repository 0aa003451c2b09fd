#!/usr/bin/env bash
# cmake/floors.cmake must stop a configuration in which an actors/ library reaches SQLite through
# another library, or a common/ library links libtorch, and accept the same project without them.
# usage: links_catches.sh FLOORS_CMAKE
set -euo pipefail
floors=$(cd "$(dirname "$1")" && pwd)/$(basename "$1")
proj=$(mktemp -d)
trap 'rm -rf "$proj"' EXIT
mkdir -p "$proj/common" "$proj/actors" "$proj/scheduler"
cat > "$proj/CMakeLists.txt" <<CMAKE
cmake_minimum_required(VERSION 3.25)
project(floors_probe LANGUAGES NONE)
add_library(SQLite::SQLite3 INTERFACE IMPORTED)
add_library(torch INTERFACE IMPORTED)
add_subdirectory(common)
add_subdirectory(scheduler)
add_subdirectory(actors)
include($floors)
CMAKE
echo 'add_library(probe_common INTERFACE)' > "$proj/common/CMakeLists.txt"
echo 'add_library(probe_store INTERFACE)
target_link_libraries(probe_store INTERFACE SQLite::SQLite3)' > "$proj/scheduler/CMakeLists.txt"
echo 'add_library(probe_actor INTERFACE)
target_link_libraries(probe_actor INTERFACE probe_common)' > "$proj/actors/CMakeLists.txt"

configure() { cmake -S "$proj" -B "$proj/build" >"$proj/out.txt" 2>&1; }
configure || { cat "$proj/out.txt"; echo "FAIL: a clean probe project was rejected"; exit 1; }

# An actor library that reaches SQLite through the store.
echo 'target_link_libraries(probe_actor INTERFACE probe_store)' >> "$proj/actors/CMakeLists.txt"
rm -rf "$proj/build"
if configure; then echo "FAIL: actors/ reaching SQLite was accepted"; exit 1; fi
grep -q 'floors: probe_actor (actors/) links SQLite::SQLite3' "$proj/out.txt" ||
  { cat "$proj/out.txt"; echo "FAIL: the message does not name the library and what it links"; exit 1; }

# A floor-0 library that links libtorch.
echo 'add_library(probe_actor INTERFACE)
target_link_libraries(probe_actor INTERFACE probe_common)' > "$proj/actors/CMakeLists.txt"
echo 'target_link_libraries(probe_common INTERFACE torch)' >> "$proj/common/CMakeLists.txt"
rm -rf "$proj/build"
if configure; then echo "FAIL: common/ linking libtorch was accepted"; exit 1; fi
grep -q 'floors: probe_common (common/) links torch' "$proj/out.txt" ||
  { cat "$proj/out.txt"; echo "FAIL: the message does not name the library and what it links"; exit 1; }
echo "links_catches: ok"
