# pianola_actors_commands: pianola env info, pianola actor, pianola eval.
add_library(pianola_actors_commands STATIC env_command.cpp actor_command.cpp eval_command.cpp)
target_link_libraries(pianola_actors_commands PUBLIC pianola_cli
                      PRIVATE pianola_actor pianola_env pianola_policy pianola_checkpoint pianola_warnings)
