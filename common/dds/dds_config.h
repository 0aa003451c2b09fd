// The embedded default DDS configurations (sources: deploy/cyclonedds-loopback.xml and
// deploy/fastdds-loopback.xml, built into the binary so that the product needs no files to run).
#pragma once

#include <string>

namespace pianola {

// Cyclone DDS XML: loopback only, unicast discovery over `max_participants` indices.
std::string cyclone_loopback_config(int max_participants);
// Fast DDS XML profiles with the participant profile "pianola_participant".
std::string fastdds_loopback_profiles(int max_participants);

inline constexpr const char* kFastDdsParticipantProfile = "pianola_participant";

}  // namespace pianola
