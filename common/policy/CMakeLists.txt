# pianola_policy: the policy registry (architecture name -> loader) and its networks on Eigen (no
# libtorch), for actors, evaluators and collectors.
add_library(pianola_policy STATIC policy.cpp registry.cpp)
target_link_libraries(pianola_policy PUBLIC pianola_common pianola_checkpoint PRIVATE Eigen3::Eigen pianola_warnings)
