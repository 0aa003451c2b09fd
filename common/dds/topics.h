// Every DDS topic pianola uses: its name, the message type it carries and its QoS profile.
//
// One list (STYLE.md, point 3): processes, `pianola topic` and the tests all look topics up here, so
// a tool can decode any pianola topic by name alone.
#pragma once

#include <span>
#include <string_view>

#include "common/dds/qos.h"
#include "common/messages.h"

namespace pianola {

struct TopicSpec {
  std::string_view name;  // DDS topic name, e.g. "pianola/transitions"
  TypeId type;
  QosProfile profile;
  std::string_view doc;
};

namespace topics {
inline constexpr std::string_view kTransitions = "pianola/transitions";
inline constexpr std::string_view kEpisodes = "pianola/episodes";
inline constexpr std::string_view kWeights = "pianola/weights";
inline constexpr std::string_view kCheckpointManifests = "pianola/checkpoint/manifests";
inline constexpr std::string_view kCheckpointChunks = "pianola/checkpoint/chunks";
inline constexpr std::string_view kSongs = "pianola/songs";
inline constexpr std::string_view kJobs = "pianola/jobs";
inline constexpr std::string_view kLeaseRequests = "pianola/lease/requests";
inline constexpr std::string_view kLeaseGrants = "pianola/lease/grants";
inline constexpr std::string_view kHeartbeats = "pianola/heartbeats";
inline constexpr std::string_view kLeaseRevocations = "pianola/lease/revocations";
inline constexpr std::string_view kJobResults = "pianola/job/results";
inline constexpr std::string_view kSubmissions = "pianola/queue/submissions";
inline constexpr std::string_view kSubmissionReplies = "pianola/queue/replies";
inline constexpr std::string_view kControlRequests = "pianola/control/requests";
inline constexpr std::string_view kControlReplies = "pianola/control/replies";
inline constexpr std::string_view kLearnerTelemetry = "pianola/telemetry/learner";
inline constexpr std::string_view kActorTelemetry = "pianola/telemetry/actor";
inline constexpr std::string_view kSchedulerTelemetry = "pianola/telemetry/scheduler";
inline constexpr std::string_view kCredit = "pianola/credit";
inline constexpr std::string_view kLabelledSteps = "pianola/dagger/steps";
inline constexpr std::string_view kDatasetAcks = "pianola/dataset/acks";
inline constexpr std::string_view kExpertVerdicts = "pianola/dagger/verdicts";
}  // namespace topics

// All topics, in a stable order.
std::span<const TopicSpec> all_topics();

// The spec of a topic by its DDS name, or nullptr.
const TopicSpec* find_topic(std::string_view name);

}  // namespace pianola
