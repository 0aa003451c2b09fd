# pianola_scheduler_commands: the daemon's thin main and the operator commands (submit, status, cancel, retry).
add_library(pianola_scheduler_commands STATIC scheduler_command.cpp submit_command.cpp status_command.cpp)
target_link_libraries(pianola_scheduler_commands PUBLIC pianola_cli
                      PRIVATE pianola_scheduler pianola_scheduling pianola_music pianola_checkpoint pianola_warnings)
