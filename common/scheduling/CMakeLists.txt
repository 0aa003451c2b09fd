# pianola_scheduling: the scheduler's clients (submissions, operator commands, the workers' lease
# protocol) over DDS. No SQLite: actors, collectors and learners link this, never the store.
add_library(pianola_scheduling STATIC client.cpp)
target_link_libraries(pianola_scheduling PUBLIC pianola_common pianola_dds PRIVATE pianola_checkpoint nlohmann_json::nlohmann_json pianola_warnings)
