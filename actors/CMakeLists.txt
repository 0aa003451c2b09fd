# actors/: floor 1, everything a simulating process links: env/ is the MuJoCo piano task, worker/ the
# stateless actor process. No SQLite, no libtorch (checked at configure time, see the top level).
add_subdirectory(env)
add_subdirectory(worker)
add_subdirectory(commands)  # pianola_actors_commands: pianola env | actor | eval
add_subdirectory(bench)     # pianola_actors_bench: pianola bench env
