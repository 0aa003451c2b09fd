# pianola_common_tools: the commands of floor 0's libraries: pianola topic, song, ckpt, plot.
add_library(pianola_common_tools STATIC topic_command.cpp song_command.cpp ckpt_command.cpp plot_command.cpp)
target_link_libraries(pianola_common_tools PUBLIC pianola_cli PRIVATE pianola_dds pianola_music pianola_checkpoint pianola_plot pianola_warnings)
