# The wire schema, compiled at build time for both DDS vendors. Nothing generated is committed.
set(PIANOLA_IDL ${CMAKE_CURRENT_SOURCE_DIR}/pianola.idl)

# Cyclone DDS (C): idlc -> pianola.c / pianola.h
idlc_generate(TARGET pianola_wire_cyclone_gen FILES ${PIANOLA_IDL} WARNINGS no-implicit-extensibility)
# The generated sources are compiled once, into this library (idlc_generate's target only carries them).
add_library(pianola_wire_cyclone STATIC)
target_link_libraries(pianola_wire_cyclone PRIVATE pianola_wire_cyclone_gen PUBLIC CycloneDDS::ddsc)
target_include_directories(pianola_wire_cyclone PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(pianola_wire_cyclone PROPERTIES LINKER_LANGUAGE C POSITION_INDEPENDENT_CODE ON)

# Fast DDS 2.9 (C++): fastddsgen -> pianola.{h,cxx}, pianolaPubSubTypes.{h,cxx}
find_program(FASTDDSGEN fastddsgen REQUIRED)
set(FASTDDS_GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/fastdds_gen)
set(FASTDDS_GEN_FILES ${FASTDDS_GEN_DIR}/pianola.cxx ${FASTDDS_GEN_DIR}/pianola.h
                      ${FASTDDS_GEN_DIR}/pianolaPubSubTypes.cxx ${FASTDDS_GEN_DIR}/pianolaPubSubTypes.h)
add_custom_command(
  OUTPUT ${FASTDDS_GEN_FILES}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${FASTDDS_GEN_DIR}
  COMMAND ${FASTDDSGEN} -replace -d ${FASTDDS_GEN_DIR} ${PIANOLA_IDL}
  DEPENDS ${PIANOLA_IDL}
  COMMENT "fastddsgen pianola.idl"
  VERBATIM)
add_library(pianola_wire_fastdds STATIC ${FASTDDS_GEN_DIR}/pianola.cxx ${FASTDDS_GEN_DIR}/pianolaPubSubTypes.cxx)
# Both generators call their header pianola.h: the Fast DDS one is reached as <fastdds_gen/pianola.h>.
target_include_directories(pianola_wire_fastdds PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(pianola_wire_fastdds PRIVATE ${FASTDDS_GEN_DIR})
target_link_libraries(pianola_wire_fastdds PUBLIC fastrtps fastcdr)
set_target_properties(pianola_wire_fastdds PROPERTIES POSITION_INDEPENDENT_CODE ON)
