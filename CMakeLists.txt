cmake_minimum_required(VERSION 3.25)
project(pianola VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(PIANOLA_WERROR "Treat warnings as errors (CI)" OFF)
option(PIANOLA_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(PIANOLA_BUILD_TESTS "Build the test suite" ON)

# Warnings apply to pianola's own targets only (generated code is compiled without them).
add_library(pianola_warnings INTERFACE)
target_compile_options(pianola_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
                                                  -Wold-style-cast -Wcast-align -Wunused -Woverloaded-virtual
                                                  -Wnull-dereference -Wimplicit-fallthrough)
if(PIANOLA_WERROR)
  target_compile_options(pianola_warnings INTERFACE -Werror)
endif()
if(PIANOLA_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Threads REQUIRED)
find_package(CycloneDDS REQUIRED)
find_package(fastcdr REQUIRED)
find_package(fastrtps 2.9 REQUIRED)
find_package(mujoco 2.2 REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Torch 1.13 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)
find_package(nlohmann_json 3.11 REQUIRED)

add_subdirectory(idl)
add_subdirectory(common)
add_subdirectory(actors)
add_subdirectory(scheduler)
add_subdirectory(collector)
add_subdirectory(learner)
add_subdirectory(deploy/fleet)
add_subdirectory(cli)
include(cmake/floors.cmake)

if(PIANOLA_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

install(FILES deploy/cyclonedds-loopback.xml deploy/cyclonedds-multihost.xml.in
              deploy/fastdds-loopback.xml deploy/fastdds-multihost.xml.in deploy/fastdds-discovery-server.xml.in
        DESTINATION share/pianola/deploy)
# Cluster recipes (deploy/CLUSTER.md): Slurm batch scripts and systemd units.
install(FILES deploy/CLUSTER.md DESTINATION share/pianola/deploy)
install(DIRECTORY deploy/slurm deploy/systemd DESTINATION share/pianola/deploy USE_SOURCE_PERMISSIONS)
