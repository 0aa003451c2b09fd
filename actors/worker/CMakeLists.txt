# pianola_actor: the stateless actor process's logic (cli/actor_command.cpp is its thin main).
add_library(pianola_actor STATIC actor.cpp)
target_include_directories(pianola_actor PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pianola_actor PUBLIC pianola_common pianola_env pianola_policy pianola_music pianola_scheduler PRIVATE pianola_warnings)
