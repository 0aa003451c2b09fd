find_package(GTest REQUIRED)
include(GoogleTest)

# Each test binary gets its own DDS domain, so binaries running in parallel never see each other.
# Tests that use pianola's real topic names (not private ones) share them within a domain: those
# binaries pass SERIAL so ctest never runs two of their cases at once.
# The team's shared corpus (MIDI files with licences); tests may read it, the product never does.
set(PIANOLA_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "the shared directory (reference/, music/)")

# PREFIX names the binary's ctest cases "<PREFIX><Suite>.<Test>" (e.g. dataset.Shard.RoundTrip...).
function(pianola_test name domain)
  cmake_parse_arguments(T "SERIAL" "TIMEOUT;PREFIX" "LIBS" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 180)
  endif()
  add_executable(${name} ${T_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE pianola_common pianola_dds pianola_checkpoint pianola_cli ${T_LIBS} GTest::gtest GTest::gtest_main pianola_warnings)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE PIANOLA_TEST_DOMAIN=${domain}
                                             PIANOLA_BINARY="$<TARGET_FILE:pianola>"
                                             PIANOLA_SHARED_DIR="${PIANOLA_SHARED_DIR}")
  add_dependencies(${name} pianola)
  set(serial FALSE)
  if(T_SERIAL)
    set(serial TRUE)
  endif()
  gtest_discover_tests(${name} TEST_PREFIX "${T_PREFIX}" PROPERTIES TIMEOUT ${T_TIMEOUT} RUN_SERIAL ${serial}
                       DISCOVERY_TIMEOUT 60)
endfunction()

pianola_test(common_unit_test 0 common/qos_test.cpp common/validate_test.cpp common/json_test.cpp common/config_test.cpp)
# common/config.h: the env's and DroQ's tables on it (DroQ's without libtorch), and a bad job config
# refused by train, learner and up before anything starts (the real binaries).
pianola_test(common_config_tables_test 0 common/config_tables_test.cpp LIBS pianola_env pianola_droq_config)
pianola_test(common_config_cli_test 68 common/config_cli_test.cpp)
# common/music (MIDI, trajectories) and common/policy (the Eigen policy).
pianola_test(common_music_test 0 common/music_test.cpp LIBS pianola_music)
# common/dataset: RP1M++ shards on real HDF5 files (round trip, bad input, atomicity, merge, the
# sampler), `pianola dataset` as the real binary, and an export read back by python3-h5py.
pianola_test(common_dataset_test 0 PREFIX dataset. common/dataset_test.cpp common/dataset_cli_test.cpp
             LIBS pianola_dataset pianola_music nlohmann_json::nlohmann_json)
target_compile_definitions(common_dataset_test PRIVATE PIANOLA_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
pianola_test(common_policy_test 0 common/policy_test.cpp LIBS pianola_policy)
# common/scheduling: reading the daemon's status body.
pianola_test(common_status_body_test 0 common/status_body_test.cpp LIBS pianola_scheduling)
# common/plot: canvas, font, PNG (decoded here), CSV errors, charts, `pianola plot`.
pianola_test(common_plot_test 0 common/plot_test.cpp LIBS pianola_plot)
find_package(ZLIB QUIET)
if(ZLIB_FOUND)
  target_link_libraries(common_plot_test PRIVATE ZLIB::ZLIB)
  target_compile_definitions(common_plot_test PRIVATE PIANOLA_TEST_ZLIB)
endif()
pianola_test(common_bus_roundtrip_test 61 common/bus_roundtrip_test.cpp)
pianola_test(common_bus_delivery_test 62 common/bus_delivery_test.cpp)
pianola_test(common_topic_cli_test 63 SERIAL common/topic_cli_test.cpp)

# actors/: the assignment solver, hand and piano models, the task, `pianola env info`.
pianola_test(actors_assignment_test 0 actors/assignment_test.cpp actors/metrics_test.cpp LIBS pianola_env)
pianola_test(actors_hands_test 0 actors/hands_test.cpp LIBS pianola_env)
pianola_test(actors_env_test 0 actors/env_test.cpp LIBS pianola_env pianola_music)
pianola_test(actors_broadphase_test 0 actors/broadphase_test.cpp LIBS pianola_env pianola_music)
pianola_test(actors_actuation_test 0 actors/actuation_test.cpp LIBS pianola_env pianola_music)
pianola_test(actors_rollout_test 0 actors/rollout_test.cpp LIBS pianola_rollout pianola_policy pianola_music)

# common/: archives, hashes, checkpoints over DDS.
pianola_test(common_archive_test 0 common/archive_test.cpp)
pianola_test(common_checkpoint_test 64 common/checkpoint_test.cpp)

# learner/: DroQ, replay, rate limiting, the Eigen policy against libtorch's, every registry algorithm.
pianola_test(learner_unit_test 0 learner/rate_limiter_test.cpp learner/replay_test.cpp learner/droq_test.cpp
             learner/dagger_tracker_test.cpp
             learner/policy_match_test.cpp learner/registry_test.cpp learner/telemetry_test.cpp learner/blas_info_test.cpp
             LIBS pianola_learner pianola_policy)
# DroQ's target, losses and Polyak rule on hand-computed tensors (includes libtorch: its flags).
pianola_test(learner_droq_losses_test 0 learner/droq_losses_test.cpp LIBS pianola_learner ${TORCH_LIBRARIES})
target_compile_options(learner_droq_losses_test PRIVATE ${TORCH_CXX_FLAGS})
# The DAgger student (bc): its config, its NLL by hand, learning a synthetic expert, the Eigen
# policy on its weights, save/load.
pianola_test(learner_bc_test 0 learner/bc_test.cpp LIBS pianola_learner ${TORCH_LIBRARIES} pianola_policy)
target_compile_options(learner_bc_test PRIVATE ${TORCH_CXX_FLAGS})
# learner + actors as real processes, real signals (they share pianola's real topic names: SERIAL).
pianola_test(learner_fleet_test 65 SERIAL learner/fleet_test.cpp)
# A specialist learns the easiest built-in task (`pianola train` + `pianola eval`, real processes):
# a few minutes, serial so that it has the machine's two cores.
pianola_test(learner_learning_test 74 SERIAL TIMEOUT 600 learner/learning_test.cpp)
# the learner service in process resuming with its replay file (real topic names: SERIAL).
pianola_test(learner_resume_test 73 SERIAL learner/resume_test.cpp LIBS pianola_learner pianola_music)
pianola_test(scheduler_store_test 0 scheduler/store_test.cpp LIBS pianola_scheduler pianola_music)
# the scheduler daemon and its commands as real processes (real topic names: SERIAL).
pianola_test(scheduler_daemon_test 66 SERIAL scheduler/daemon_test.cpp LIBS pianola_scheduler pianola_scheduling)
# deploy/fleet: the monitor's model.
pianola_test(deploy_monitor_test 0 deploy/monitor_test.cpp LIBS pianola_fleet)
pianola_test(actors_env_info_test 0 actors/env_info_test.cpp)
# learners and actors working by lease under the scheduler, `pianola up`; kill -9 of scheduler and learner.
pianola_test(scheduler_lease_fleet_test 67 SERIAL scheduler/lease_fleet_test.cpp LIBS pianola_scheduler pianola_scheduling)

# Multi-host (issue 6): scheduler, learner and two actors in four network namespaces joined by veths
# and a bridge, discovery across them, one actor host cut off mid-run. Needs root and `ip netns`;
# exits 77 (skipped) otherwise.
add_test(NAME multihost_netns_fleet
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/multihost/netns_fleet.sh $<TARGET_FILE:pianola>)
set_tests_properties(multihost_netns_fleet PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300 RUN_SERIAL TRUE)

# The floors (README, "Architecture"): no #include climbs or crosses a floor (floors.sh), no library
# links what its floor forbids (cmake/floors.cmake, at configure time); each checker must also catch a
# planted violation.
add_test(NAME layout_floors COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layout/floors.sh ${PROJECT_SOURCE_DIR})
add_test(NAME layout_floors_catches COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layout/floors_catches.sh)
add_test(NAME layout_links_catches
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layout/links_catches.sh ${PROJECT_SOURCE_DIR}/cmake/floors.cmake)

# collector/: DAgger end to end with real processes (expert served over DDS, student learner,
# collectors, the recorder; SIGKILL of each), exact relabelling, experts refused.
pianola_test(collector_dagger_test 75 SERIAL TIMEOUT 600 collector/dagger_test.cpp
             LIBS pianola_dataset pianola_music pianola_policy pianola_checkpoint)
# collector/: the pipeline under the scheduler (submit --collect; leased learner, actor and collector;
# the specialist's success releases its dagger job; the dataset has its trajectories).
pianola_test(collector_pipeline_test 76 SERIAL TIMEOUT 300 collector/pipeline_test.cpp
             LIBS pianola_dataset pianola_scheduling)
