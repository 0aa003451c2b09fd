# pianola_music: Standard MIDI Files -> songs -> note trajectories, clips and goal windows. No MuJoCo.
add_library(pianola_music STATIC midi.cpp trajectory.cpp builtin.cpp)
target_include_directories(pianola_music PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pianola_music PRIVATE pianola_warnings)
