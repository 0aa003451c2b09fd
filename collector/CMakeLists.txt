# collector/: floor 2. The DAgger collector: an actor whose steps go through an expert-relabelling
# sink (RP1M++ collection, issue 15).
add_library(pianola_collector STATIC dagger_sink.cpp collector.cpp)
target_link_libraries(pianola_collector PUBLIC pianola_common pianola_dds pianola_actor
                      PRIVATE pianola_env pianola_rollout pianola_policy pianola_checkpoint pianola_music pianola_warnings)
add_library(pianola_collector_commands STATIC commands/collector_command.cpp)
target_link_libraries(pianola_collector_commands PUBLIC pianola_cli PRIVATE pianola_collector pianola_warnings)
# pianola_collector_bench: pianola bench collector (collector vs plain actor steps/s).
add_library(pianola_collector_bench STATIC bench/bench_collector.cpp)
target_link_libraries(pianola_collector_bench PUBLIC pianola_cli PRIVATE pianola_collector pianola_actor pianola_env
                      pianola_rollout pianola_policy pianola_music pianola_dds pianola_warnings)
