# pianola_dds: the two-vendor DDS bus (Cyclone or Fast DDS chosen at run time), codecs (the only code
# that sees generated types), QoS profiles, the topic registry and validation of received samples.

# Embed the default loopback configs from deploy/ so the product needs no files to run.
file(READ ${PROJECT_SOURCE_DIR}/deploy/cyclonedds-loopback.xml PIANOLA_CYCLONE_XML)
file(READ ${PROJECT_SOURCE_DIR}/deploy/fastdds-loopback.xml PIANOLA_FASTDDS_XML)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${PROJECT_SOURCE_DIR}/deploy/cyclonedds-loopback.xml ${PROJECT_SOURCE_DIR}/deploy/fastdds-loopback.xml)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/dds_config_embedded.inc.tmp
     "// Generated from deploy/*.xml by common/dds/CMakeLists.txt. Do not edit.\n"
     "static const char* const kCycloneLoopbackXml = R\"pianola_xml(${PIANOLA_CYCLONE_XML})pianola_xml\";\n"
     "static const char* const kFastDdsLoopbackXml = R\"pianola_xml(${PIANOLA_FASTDDS_XML})pianola_xml\";\n")
configure_file(${CMAKE_CURRENT_BINARY_DIR}/dds_config_embedded.inc.tmp ${CMAKE_CURRENT_BINARY_DIR}/dds_config_embedded.inc COPYONLY)

add_library(pianola_dds STATIC
  bus.cpp
  dds_config.cpp
  qos.cpp
  topics.cpp
  validate.cpp
  cyclone_codec.cpp
  cyclone_backend.cpp
  fastdds_codec.cpp
  fastdds_backend.cpp)
target_include_directories(pianola_dds PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(pianola_dds PUBLIC pianola_common PRIVATE pianola_warnings pianola_wire_cyclone pianola_wire_fastdds)
