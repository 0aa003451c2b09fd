# pianola_learner_commands: pianola learner (one clip, or jobs by lease from the scheduler).
add_library(pianola_learner_commands STATIC learner_command.cpp)
target_link_libraries(pianola_learner_commands PUBLIC pianola_cli PRIVATE pianola_learner pianola_env pianola_warnings)
