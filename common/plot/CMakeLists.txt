# pianola_plot: PNG line charts drawn by pianola itself (canvas, built-in font, PNG encoder, CSV
# columns). Links only pianola_common, and zlib when it is installed (smaller PNGs; without it the
# PNGs hold stored deflate blocks).
add_library(pianola_plot STATIC canvas.cpp chart.cpp csv.cpp font.cpp png.cpp)
target_link_libraries(pianola_plot PUBLIC pianola_common PRIVATE pianola_warnings)
find_package(ZLIB QUIET)
if(ZLIB_FOUND)
  target_link_libraries(pianola_plot PRIVATE ZLIB::ZLIB)
  target_compile_definitions(pianola_plot PRIVATE PIANOLA_PLOT_ZLIB)
endif()
