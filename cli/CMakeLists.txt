# cli/: the front door only. `pianola` is a table of the commands each component owns (main.cpp) and
# of the benchmarks (bench_command.cpp); `pianola-learner` is the same for the commands that need
# libtorch, so that nothing else ever loads it (`pianola learner` and `pianola bench learner` exec it).
add_executable(pianola main.cpp bench_command.cpp)
target_compile_definitions(pianola PRIVATE PIANOLA_VERSION="${PROJECT_VERSION}")
target_link_libraries(pianola PRIVATE pianola_common_tools pianola_common_bench pianola_dataset_tools pianola_dataset_bench
                      pianola_dataset_recorder pianola_actors_commands pianola_actors_bench pianola_collector_commands
                      pianola_collector_bench
                      pianola_scheduler_commands pianola_scheduler_bench pianola_fleet pianola_fleet_bench pianola_warnings)
install(TARGETS pianola RUNTIME DESTINATION bin)

add_executable(pianola-learner learner_main.cpp)
target_link_libraries(pianola-learner PRIVATE pianola_learner_commands pianola_learner_bench pianola_warnings)
add_dependencies(pianola pianola-learner)
install(TARGETS pianola-learner RUNTIME DESTINATION bin)
