# pianola_learner: DroQ in libtorch, the replay buffer, the samples-per-insert limiter. Only droq.cpp
# (and the benchmark) include <torch/torch.h>.
add_library(pianola_learner STATIC droq_config.cpp rate_limiter.cpp replay.cpp droq.cpp bench_learner.cpp)
target_include_directories(pianola_learner PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(pianola_learner PRIVATE ${TORCH_CXX_FLAGS})
target_link_libraries(pianola_learner PUBLIC pianola_common pianola_music PRIVATE ${TORCH_LIBRARIES} pianola_warnings)
