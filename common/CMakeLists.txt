# common/: floor 0. Nothing here links MuJoCo, libtorch or SQLite (tests/layout checks it), so every
# room above can use any of it. pianola_common itself is the core every library links: the plain
# message types, Status, typed config fields, logging, JSON, processes, signals, hashes.
add_library(pianola_common STATIC config.cpp dagger_config.cpp json.cpp log.cpp process.cpp sha256.cpp shutdown.cpp text.cpp)
target_include_directories(pianola_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pianola_common PUBLIC Threads::Threads PRIVATE pianola_warnings)
# SHA-256 (common/sha256.h) comes from OpenSSL's libcrypto.
target_link_libraries(pianola_common PRIVATE OpenSSL::Crypto)

add_subdirectory(dds)         # pianola_dds: the Bus, both vendors' backends and codecs, QoS, topics, validation
add_subdirectory(music)       # pianola_music: MIDI, songs, trajectories, clips, goal windows, built-in songs
add_subdirectory(policy)      # pianola_policy: the policy registry and its Eigen networks (no libtorch)
add_subdirectory(checkpoint)  # pianola_checkpoint: the archive format, checkpoints over DDS, the file store
add_subdirectory(scheduling)  # pianola_scheduling: the scheduler's clients (submit, control, leases), no SQLite
add_subdirectory(plot)        # pianola_plot: PNG line charts (canvas, bitmap font, PNG encoder, CSV columns)
add_subdirectory(dataset)     # pianola_dataset: RP1M++ shards (HDF5), readers, sampler, export; pianola dataset
add_subdirectory(cli)         # pianola_cli: flags, the Command type, the flags every job command shares
add_subdirectory(tools)       # pianola_common_tools: pianola topic | song | ckpt | plot
add_subdirectory(bench)       # pianola_common_bench: pianola bench transport
