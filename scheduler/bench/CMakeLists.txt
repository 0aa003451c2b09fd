# pianola_scheduler_bench: pianola bench scheduler (virtual fleets against raw SQLite durable commits).
add_library(pianola_scheduler_bench STATIC bench_scheduler.cpp virtual_fleet.cpp coordinator.cpp baseline.cpp report.cpp)
target_link_libraries(pianola_scheduler_bench PRIVATE pianola_cli pianola_scheduler pianola_scheduling pianola_music pianola_warnings)
