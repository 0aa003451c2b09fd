# deploy/fleet: floor 3, fleet orchestration. pianola up (the whole pipeline on one machine), agent (a
# node's supervisor), train (one specialist end to end), monitor (the live view), and the supervisor
# they share: they launch and watch the processes of the rooms below, and link none of their libraries
# but the clients and the config tables (the env's, DroQ's without libtorch) that check a job's config
# before any child starts.
add_library(pianola_fleet STATIC up_command.cpp agent_command.cpp train_command.cpp config_checks.cpp supervisor.cpp monitor.cpp
                                  monitor_command.cpp)
target_link_libraries(pianola_fleet PUBLIC pianola_cli PRIVATE pianola_dds pianola_music pianola_scheduling pianola_env
                      pianola_droq_config pianola_checkpoint pianola_warnings)
add_subdirectory(bench)  # pianola_fleet_bench: pianola bench fleet | join
