# pianola_dataset: the RP1M++ dataset format (HDF5 shards per clip), its writer, readers, the
# window sampler for learners, summaries and the robomimic-style export. Floor 0: no MuJoCo,
# libtorch or SQLite; learners read datasets without depending on collector/.
find_package(HDF5 REQUIRED COMPONENTS C)
# Visible everywhere, so that the tests and cli/ that link pianola_dataset resolve it too.
set_target_properties(HDF5::HDF5 PROPERTIES IMPORTED_GLOBAL TRUE)
add_library(pianola_dataset STATIC atomic.cpp h5.cpp validate.cpp writer.cpp reader.cpp files.cpp sampler.cpp summary.cpp
                                   export.cpp)
target_link_libraries(pianola_dataset PUBLIC pianola_common pianola_music HDF5::HDF5 PRIVATE pianola_warnings)
# The version stamped into every shard (as cli/ stamps `pianola version`).
target_compile_definitions(pianola_dataset PRIVATE PIANOLA_VERSION="${PROJECT_VERSION}")

# pianola_dataset_tools: `pianola dataset inspect | export` (commands.h: other rooms add verbs).
add_library(pianola_dataset_tools STATIC dataset_command.cpp)
target_link_libraries(pianola_dataset_tools PUBLIC pianola_cli PRIVATE pianola_dataset pianola_warnings)

# pianola_dataset_bench: `pianola bench dataset` (synthetic but realistic shards, bench/synthetic.h).
add_library(pianola_dataset_bench STATIC bench/bench_dataset.cpp bench/synthetic.cpp)
target_link_libraries(pianola_dataset_bench PRIVATE pianola_cli pianola_dataset pianola_warnings)

# pianola_dataset_recorder: the recorder process (recorder.h: collectors' LabelledSteps -> shards,
# acknowledged over DDS) and its `pianola dataset record` verb.
add_library(pianola_dataset_recorder STATIC recorder.cpp record_command.cpp)
target_link_libraries(pianola_dataset_recorder PUBLIC pianola_cli pianola_dds PRIVATE pianola_dataset pianola_checkpoint pianola_warnings)
