# pianola_rollout: the one episode loop (env + controller + seeded rng -> episode), for the actor,
# `pianola eval` and collectors. No DDS.
add_library(pianola_rollout STATIC rollout.cpp)
target_link_libraries(pianola_rollout PUBLIC pianola_env pianola_policy PRIVATE pianola_warnings)
