# learner/: floor 2. pianola_learner: the learning algorithms (algorithm.h, one entry each in
# registry.cpp; DroQ and the DAgger student bc, in libtorch), the replay buffer, the
# samples-per-insert limiter, and the learner service around any algorithm (service.cpp,
# checkpoints.cpp, telemetry.cpp). Only droq.cpp, its losses (droq_losses.cpp, behind the
# learner-internal droq_losses.h), bc.cpp and the benchmark include libtorch headers, and only the light ones (torch/types.h, torch/autograd.h, torch/utils.h,
# torch/cuda.h; not torch/torch.h, whose nn/optim/data/serialize parts are unused):
# about 20 s per TU. Torch's include directories come from imported targets, so they are -isystem.
# pianola_droq_config: the algorithms' configs (DroqConfig, BcConfig) and the service's ServiceConfig
# (learner.*) with their field tables alone, without libtorch, so that the commands that start
# learners from the pianola binary (train, up) check droq.* and bc.* keys before starting any.
add_library(pianola_droq_config STATIC droq_config.cpp bc_config.cpp service_config.cpp)
target_link_libraries(pianola_droq_config PUBLIC pianola_common PRIVATE pianola_warnings)
add_library(pianola_learner STATIC rate_limiter.cpp replay.cpp droq.cpp droq_losses.cpp algorithm.cpp droq_algorithm.cpp
                                   bc.cpp bc_algorithm.cpp registry.cpp checkpoints.cpp telemetry.cpp blas_info.cpp
                                   service.cpp leased.cpp dagger_tracker.cpp state_text.cpp)
target_compile_options(pianola_learner PRIVATE ${TORCH_CXX_FLAGS})
target_link_libraries(pianola_learner PUBLIC pianola_common pianola_droq_config pianola_dds pianola_music pianola_scheduling
                      PRIVATE ${TORCH_LIBRARIES} ${CMAKE_DL_LIBS} pianola_policy pianola_checkpoint pianola_warnings)
add_subdirectory(commands)  # pianola_learner_commands: pianola learner
add_subdirectory(bench)     # pianola_learner_bench: pianola bench learner
