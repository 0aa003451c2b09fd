# pianola_learner_bench: pianola bench learner (DroQ updates against a same-run GEMM).
add_library(pianola_learner_bench STATIC bench_learner.cpp)
target_compile_options(pianola_learner_bench PRIVATE ${TORCH_CXX_FLAGS})
target_link_libraries(pianola_learner_bench PRIVATE pianola_cli pianola_learner ${TORCH_LIBRARIES} pianola_warnings)
