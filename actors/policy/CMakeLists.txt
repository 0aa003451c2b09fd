# pianola_policy: the DroQ actor network on Eigen (no libtorch), for actors and evaluators.
add_library(pianola_policy STATIC policy.cpp)
target_include_directories(pianola_policy PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pianola_policy PRIVATE Eigen3::Eigen pianola_warnings)
