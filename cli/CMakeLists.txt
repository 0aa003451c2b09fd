# cli: the `pianola` command (thin main) and the DDS tools every deployment needs.
add_library(pianola_commands STATIC topic_command.cpp bench_command.cpp bench_transport.cpp bench_env.cpp bench_fleet.cpp bench_scheduler.cpp bench_join.cpp song_command.cpp env_command.cpp ckpt_command.cpp job_args.cpp actor_command.cpp train_command.cpp eval_command.cpp scheduler_command.cpp submit_command.cpp status_command.cpp up_command.cpp agent_command.cpp supervisor.cpp monitor.cpp monitor_command.cpp)
target_link_libraries(pianola_commands PUBLIC pianola_common PRIVATE pianola_music pianola_env pianola_actor pianola_policy pianola_scheduler pianola_warnings)

add_executable(pianola main.cpp)
target_compile_definitions(pianola PRIVATE PIANOLA_VERSION="${PROJECT_VERSION}")
target_link_libraries(pianola PRIVATE pianola_commands pianola_warnings)
install(TARGETS pianola RUNTIME DESTINATION bin)

# The only binary that links libtorch; `pianola learner` and `pianola bench learner` exec it.
add_executable(pianola-learner learner_main.cpp learner_command.cpp)
target_link_libraries(pianola-learner PRIVATE pianola_learner pianola_commands pianola_env pianola_warnings)
add_dependencies(pianola pianola-learner)
install(TARGETS pianola-learner RUNTIME DESTINATION bin)
