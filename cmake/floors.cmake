# The floors, checked at configure time: a library links nothing that its floor forbids.
#
#   floor 0  common/                 no MuJoCo, no libtorch, no SQLite
#   floor 1  actors/, scheduler/     actors: no libtorch, no SQLite; scheduler: no libtorch
#   floor 2  collector/, learner/    collector: no libtorch, no SQLite
#   floor 3  deploy/                 fleet orchestration
#   floor 4  cli/                    the front door
#
# Only the scheduler's store links SQLite and only learners link libtorch. The matching rule for
# #include lines is checked by tests/layout/floors.sh (a ctest).

# Every library and executable defined under `dir` (recursively).
function(pianola_targets_under dir out)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(sub IN LISTS subdirs)
    pianola_targets_under(${sub} more)
    list(APPEND targets ${more})
  endforeach()
  set(${out} ${targets} PARENT_SCOPE)
endfunction()

# Everything `target` links, directly or through other targets (PRIVATE dependencies of static
# libraries included: they end up in the same executables).
function(pianola_link_closure target out)
  set(seen "")
  set(todo ${target})
  while(todo)
    list(POP_FRONT todo t)
    if(t IN_LIST seen)
      continue()
    endif()
    list(APPEND seen ${t})
    if(NOT TARGET ${t})
      continue()
    endif()
    get_target_property(type ${t} TYPE)
    set(deps "")
    if(NOT type STREQUAL "INTERFACE_LIBRARY")
      get_target_property(direct ${t} LINK_LIBRARIES)
      if(direct)
        list(APPEND deps ${direct})
      endif()
    endif()
    get_target_property(iface ${t} INTERFACE_LINK_LIBRARIES)
    if(iface)
      list(APPEND deps ${iface})
    endif()
    foreach(d IN LISTS deps)
      string(REGEX REPLACE "^\\$<LINK_ONLY:(.*)>$" "\\1" d "${d}")
      if(NOT d MATCHES "^\\$<")
        list(APPEND todo ${d})
      endif()
    endforeach()
  endwhile()
  set(${out} ${seen} PARENT_SCOPE)
endfunction()

# Fails the configuration when one of `targets` links one of the forbidden names; each forbidden
# entry is a regular expression matched against target names and library paths.
function(pianola_forbid_target_links targets where why)
  foreach(t IN LISTS targets)
    pianola_link_closure(${t} closure)
    foreach(item IN LISTS closure)
      foreach(pattern IN LISTS ARGN)
        if(item MATCHES "${pattern}")
          message(FATAL_ERROR "floors: ${t} (${where}) links ${item}, but ${why} (cmake/floors.cmake)")
        endif()
      endforeach()
    endforeach()
  endforeach()
endfunction()

# The same for every target defined under `dir`.
function(pianola_forbid_links dir why)
  pianola_targets_under(${PROJECT_SOURCE_DIR}/${dir} targets)
  pianola_forbid_target_links("${targets}" "${dir}/" "${why}" ${ARGN})
endfunction()

set(PIANOLA_SQLITE_PATTERNS "^SQLite::" "sqlite3")
set(PIANOLA_TORCH_PATTERNS "^torch$" "^torch_" "^c10" "libtorch" "libc10")
set(PIANOLA_MUJOCO_PATTERNS "^mujoco::" "libmujoco")

pianola_forbid_links(common "floor 0 links no MuJoCo, libtorch or SQLite"
                     ${PIANOLA_SQLITE_PATTERNS} ${PIANOLA_TORCH_PATTERNS} ${PIANOLA_MUJOCO_PATTERNS})
pianola_forbid_links(actors "actors link neither SQLite nor libtorch" ${PIANOLA_SQLITE_PATTERNS} ${PIANOLA_TORCH_PATTERNS})
pianola_forbid_links(scheduler "only learners link libtorch" ${PIANOLA_TORCH_PATTERNS})
# `pianola` itself never loads libtorch: the commands that need it live in pianola-learner.
if(TARGET pianola)
  pianola_forbid_target_links(pianola "the pianola binary" "only pianola-learner links libtorch" ${PIANOLA_TORCH_PATTERNS})
endif()
if(EXISTS ${PROJECT_SOURCE_DIR}/collector/CMakeLists.txt)
  pianola_forbid_links(collector "collectors link neither SQLite nor libtorch"
                       ${PIANOLA_SQLITE_PATTERNS} ${PIANOLA_TORCH_PATTERNS})
endif()
