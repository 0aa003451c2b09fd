# pianola_fleet_bench: pianola bench fleet (one learner + N actors) and bench join (fleet join time).
add_library(pianola_fleet_bench STATIC bench_fleet.cpp bench_join.cpp)
target_link_libraries(pianola_fleet_bench PRIVATE pianola_cli pianola_dds pianola_env pianola_music pianola_scheduling pianola_warnings)
