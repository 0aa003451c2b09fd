# pianola_actor: the stateless actor process's logic (actors/commands/actor_command.cpp is its thin main).
add_library(pianola_actor STATIC actor.cpp)
target_link_libraries(pianola_actor PUBLIC pianola_common pianola_dds pianola_env pianola_policy pianola_music pianola_scheduling
                      PRIVATE pianola_checkpoint pianola_rollout pianola_warnings)
