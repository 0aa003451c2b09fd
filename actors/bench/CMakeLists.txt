# pianola_actors_bench: pianola bench env (the env against raw MuJoCo stepping).
add_library(pianola_actors_bench STATIC bench_env.cpp)
target_link_libraries(pianola_actors_bench PRIVATE pianola_cli pianola_env pianola_music pianola_warnings)
