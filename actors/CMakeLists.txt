# actors/: floor 1, everything a simulating process links: env/ is the MuJoCo piano task, rollout/ its
# episode loop, worker/ the stateless actor process. No SQLite, no libtorch (checked at configure
# time, see the top level).
add_subdirectory(env)
add_subdirectory(rollout)  # pianola_rollout: one episode of the task with a controller
add_subdirectory(worker)
add_subdirectory(commands)  # pianola_actors_commands: pianola env | actor | eval
add_subdirectory(bench)     # pianola_actors_bench: pianola bench env
# `pianola eval` plays its episodes through the rollout.
target_link_libraries(pianola_actors_commands PRIVATE pianola_rollout)
