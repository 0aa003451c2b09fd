#include "common/dds/topics.h"

#include <array>

namespace pianola {

namespace {
using P = QosProfile;
constexpr std::array kTopics = {
    TopicSpec{topics::kTransitions, TypeId::kTransitionBatch, P::kTransitions,
              "actor -> learner: batches of up to 64 consecutive environment steps"},
    TopicSpec{topics::kEpisodes, TypeId::kEpisodeStats, P::kControl,
              "actor -> learner, monitor: one summary per finished episode"},
    TopicSpec{topics::kWeights, TypeId::kPolicyWeights, P::kWeights,
              "learner -> actors: latest policy per job (transient-local)"},
    TopicSpec{topics::kCheckpointManifests, TypeId::kCheckpointManifest, P::kCheckpoints,
              "learner, store -> anyone: checkpoint manifests"},
    TopicSpec{topics::kCheckpointChunks, TypeId::kCheckpointChunk, P::kCheckpoints,
              "learner, store -> anyone: hashed checkpoint chunks"},
    TopicSpec{topics::kSongs, TypeId::kSong, P::kWeights, "scheduler -> workers: songs by id"},
    TopicSpec{topics::kJobs, TypeId::kJobSpec, P::kWeights,
              "job owner (learner, scheduler) -> actors: song, clip, seed and config of a job"},
    TopicSpec{topics::kLeaseRequests, TypeId::kLeaseRequest, P::kControl, "workers -> scheduler: asking for work"},
    TopicSpec{topics::kLeaseGrants, TypeId::kLeaseGrant, P::kControl, "scheduler -> workers: granted work"},
    TopicSpec{topics::kHeartbeats, TypeId::kHeartbeat, P::kTelemetry,
              "workers -> scheduler: liveness, held leases and their progress"},
    TopicSpec{topics::kLeaseRevocations, TypeId::kLeaseRevocation, P::kControl,
              "scheduler -> workers: a lease named in a heartbeat is no longer held; stop that job"},
    TopicSpec{topics::kJobResults, TypeId::kJobResult, P::kControl, "workers -> scheduler: finished or failed jobs"},
    TopicSpec{topics::kSubmissions, TypeId::kQueueSubmission, P::kControl, "clients -> scheduler: song queues"},
    TopicSpec{topics::kSubmissionReplies, TypeId::kSubmissionReply, P::kControl,
              "scheduler -> clients: queue ids and rejections"},
    TopicSpec{topics::kControlRequests, TypeId::kControlRequest, P::kControl,
              "clients -> scheduler: status, cancel, retry"},
    TopicSpec{topics::kControlReplies, TypeId::kControlReply, P::kControl, "scheduler -> clients: answers"},
    TopicSpec{topics::kLearnerTelemetry, TypeId::kLearnerTelemetry, P::kTelemetry,
              "learner -> monitor: losses, rates, replay size"},
    TopicSpec{topics::kActorTelemetry, TypeId::kActorTelemetry, P::kTelemetry,
              "actor -> monitor: steps/s, inference time, policy version"},
    TopicSpec{topics::kSchedulerTelemetry, TypeId::kSchedulerTelemetry, P::kTelemetry,
              "scheduler -> monitor: jobs by state, fleet size, grants, recent failures"},
    TopicSpec{topics::kCredit, TypeId::kInsertCredit, P::kWeights,
              "learner -> actors, scheduler: transitions the job accepts now (the insert side of the ratio)"},
    TopicSpec{topics::kLabelledSteps, TypeId::kLabelledSteps, P::kTransitions,
              "collector -> student learner, recorder: DAgger steps relabelled with the expert's action"},
    TopicSpec{topics::kExpertVerdicts, TypeId::kExpertVerdict, P::kControl,
              "collector -> student learner: the expert accepted, or refused with the reason (fails the job)"},
    TopicSpec{topics::kDatasetAcks, TypeId::kDatasetAck, P::kControl,
              "recorder -> collectors, student learner: trajectories safely in a dataset shard"},
};
}  // namespace

std::span<const TopicSpec> all_topics() { return kTopics; }

const TopicSpec* find_topic(std::string_view name) {
  for (const auto& t : kTopics)
    if (t.name == name) return &t;
  return nullptr;
}

}  // namespace pianola
