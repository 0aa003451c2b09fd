#include "common/dds/dds_config.h"

#include "dds_config_embedded.inc"  // generated from deploy/*.xml by common/CMakeLists.txt

namespace pianola {

namespace {
std::string replace_all(std::string text, const std::string& from, const std::string& to) {
  for (size_t pos = 0; (pos = text.find(from, pos)) != std::string::npos; pos += to.size())
    text.replace(pos, from.size(), to);
  return text;
}
}  // namespace

std::string cyclone_loopback_config(int max_participants) {
  return replace_all(kCycloneLoopbackXml, "@MAX_PARTICIPANT_INDEX@", std::to_string(max_participants - 1));
}

std::string fastdds_loopback_profiles(int max_participants) {
  return replace_all(kFastDdsLoopbackXml, "@MAX_PARTICIPANT_INDEX_PLUS_ONE@", std::to_string(max_participants));
}

}  // namespace pianola
