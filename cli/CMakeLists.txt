# cli: the `pianola` command (thin main) and the DDS tools every deployment needs.
add_library(pianola_commands STATIC topic_command.cpp bench_command.cpp bench_transport.cpp bench_env.cpp song_command.cpp env_command.cpp)
target_link_libraries(pianola_commands PUBLIC pianola_common PRIVATE pianola_music pianola_env pianola_warnings)

add_executable(pianola main.cpp)
target_compile_definitions(pianola PRIVATE PIANOLA_VERSION="${PROJECT_VERSION}")
target_link_libraries(pianola PRIVATE pianola_commands pianola_warnings)
install(TARGETS pianola RUNTIME DESTINATION bin)
