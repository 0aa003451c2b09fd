# actors/: everything a simulating process links. music/ has no MuJoCo (the learner rebuilds goal
# windows with it); env/ is the MuJoCo piano task.
add_subdirectory(music)
add_subdirectory(env)
add_subdirectory(policy)
add_subdirectory(worker)
