# pianola_env: the MuJoCo piano and hands (generated from primitives), the task, rewards, metrics.
add_library(pianola_env STATIC config.cpp mjcf.cpp assignment.cpp hands.cpp shadow_hand.cpp piano.cpp scene.cpp task.cpp broadphase.cpp actuation.cpp physics.cpp gravcomp.cpp)
target_link_libraries(pianola_env PUBLIC mujoco::mujoco pianola_music PRIVATE pianola_warnings)
