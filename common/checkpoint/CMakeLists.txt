# pianola_checkpoint: the archive format (checkpoints and weights), checkpoints over DDS (manifest +
# hashed chunks), and the store that serves a directory of checkpoint files.
add_library(pianola_checkpoint STATIC archive.cpp transport.cpp store.cpp)
target_link_libraries(pianola_checkpoint PUBLIC pianola_common pianola_dds PRIVATE pianola_warnings)
