# pianola_cli: command-line flags, the Command type of the front door's table, and the flags every
# command that defines a specialist job shares (song, config, budget).
add_library(pianola_cli STATIC args.cpp job_args.cpp)
target_link_libraries(pianola_cli PUBLIC pianola_common pianola_dds PRIVATE pianola_music pianola_checkpoint pianola_warnings)
