# common: plain message types, QoS profiles, topic registry, and the two-vendor DDS bus.

# Embed the default loopback configs from deploy/ so the product needs no files to run.
file(READ ${PROJECT_SOURCE_DIR}/deploy/cyclonedds-loopback.xml PIANOLA_CYCLONE_XML)
file(READ ${PROJECT_SOURCE_DIR}/deploy/fastdds-loopback.xml PIANOLA_FASTDDS_XML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${PROJECT_SOURCE_DIR}/deploy/cyclonedds-loopback.xml ${PROJECT_SOURCE_DIR}/deploy/fastdds-loopback.xml)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/dds_config_embedded.inc.tmp
     "// Generated from deploy/*.xml by common/CMakeLists.txt. Do not edit.\n"
     "static const char* const kCycloneLoopbackXml = R\"pianola_xml(${PIANOLA_CYCLONE_XML})pianola_xml\";\n"
     "static const char* const kFastDdsLoopbackXml = R\"pianola_xml(${PIANOLA_FASTDDS_XML})pianola_xml\";\n")
configure_file(${CMAKE_CURRENT_BINARY_DIR}/dds_config_embedded.inc.tmp ${CMAKE_CURRENT_BINARY_DIR}/dds_config_embedded.inc COPYONLY)

add_library(pianola_common STATIC
  archive.cpp
  args.cpp
  checkpoint_transport.cpp
  bus.cpp
  dds_config.cpp
  json.cpp
  log.cpp
  process.cpp
  qos.cpp
  sha256.cpp
  shutdown.cpp
  topics.cpp
  validate.cpp
  cyclone_codec.cpp
  cyclone_backend.cpp
  fastdds_codec.cpp
  fastdds_backend.cpp)
target_include_directories(pianola_common PUBLIC ${PROJECT_SOURCE_DIR} PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(pianola_common PUBLIC Threads::Threads PRIVATE pianola_warnings pianola_wire_cyclone pianola_wire_fastdds)
