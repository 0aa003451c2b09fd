# pianola_music: Standard MIDI Files -> songs -> note trajectories, clips and goal windows, and the
# built-in songs. No MuJoCo: the scheduler cuts clips and learners rebuild goal windows with it.
add_library(pianola_music STATIC midi.cpp trajectory.cpp builtin.cpp)
target_link_libraries(pianola_music PUBLIC pianola_common PRIVATE pianola_warnings)
