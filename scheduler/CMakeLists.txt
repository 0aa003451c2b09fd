# pianola_scheduler: the scheduler's durable store (queues, songs, jobs, leases in SQLite) and the
# daemon that serves it over DDS (daemon.h), and the clients of that daemon (client.h: submissions,
# control requests, the workers' lease protocol).
add_library(pianola_scheduler STATIC store.cpp daemon.cpp client.cpp)
target_include_directories(pianola_scheduler PUBLIC ${PROJECT_SOURCE_DIR})
# SQLite (imported as SQLite::SQLite3 by CMake's FindSQLite3) is public so that tests (and tools) may open the database file directly.
target_link_libraries(pianola_scheduler PUBLIC SQLite::SQLite3 pianola_common PRIVATE pianola_music pianola_warnings)
