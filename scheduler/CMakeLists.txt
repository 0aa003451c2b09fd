# scheduler/: floor 1. pianola_scheduler is the scheduler's durable store (queues, songs, jobs, leases
# in SQLite) and the daemon that serves it over DDS (daemon.h); it is the only library that links
# SQLite. Its clients (submit, control, the workers' lease protocol) are common/scheduling, floor 0.
# The store is one public header (store.h) over several sources split along its parts (see
# store_internal.h, the private header they share).
add_library(pianola_scheduler STATIC
            store_schema.cpp store_songs.cpp store_db.cpp store_open.cpp store_submit.cpp store_leases.cpp
            store_control.cpp store_reads.cpp daemon.cpp)
# SQLite (imported as SQLite::SQLite3 by CMake's FindSQLite3) is public so that tests (and tools) may open the database file directly.
target_link_libraries(pianola_scheduler PUBLIC SQLite::SQLite3 pianola_common pianola_dds pianola_scheduling
                      PRIVATE pianola_music pianola_checkpoint pianola_warnings)
add_subdirectory(commands)  # pianola_scheduler_commands: pianola scheduler | submit | status | cancel | retry
add_subdirectory(bench)     # pianola_scheduler_bench: pianola bench scheduler
