# pianola_common_bench: pianola bench transport (DDS, against ddsperf).
add_library(pianola_common_bench STATIC bench_transport.cpp)
target_link_libraries(pianola_common_bench PRIVATE pianola_cli pianola_dds pianola_warnings)
