// Plain C++ value types for everything pianola sends over DDS.
//
// Algorithms work on these; only the codec layer (common/dds/*_codec.cpp) sees the generated wire types.
// Each struct is declared from one field list (PIANOLA_FIELDS_<Type>) that the codecs and the JSON
// printer expand too, so a field added here and in idl/pianola.idl is carried everywhere. The meaning
// and units of each field are documented in idl/pianola.idl.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace pianola {

// Observation layout (RP1M): 979 goal + 88 keys + 1 sustain + 30 fingertip xyz + 46 hand joints.
// The goal window is the same for every hand; the rest is the hand's: a job's JobSpec carries its
// state and action sizes (from the hand registry, actors/env/hands.h), and kStateDim / kActionDim
// are only those of the default hand (Shadow E3M5, two hands).
inline constexpr int kGoalDim = 979;
inline constexpr int kStateDim = 88 + 1 + 30 + 46;            // Shadow E3M5: 165
inline constexpr int kObservationDim = kGoalDim + kStateDim;  // 1144
inline constexpr int kActionDim = 39;                         // Shadow E3M5: 2 x 19 + sustain
// The largest sizes a sample may carry for any hand (validation bounds; a job's own sizes are exact).
inline constexpr int kMaxStateDim = 1024;
inline constexpr int kMaxActionDim = 128;
// Transitions per TransitionBatch: what an actor sends by default (about 50 KB, one UDP datagram),
// and the most a reader accepts.
inline constexpr int kDefaultTransitionBatch = 32;
inline constexpr int kMaxTransitionBatch = 64;
// Steps per LabelledSteps chunk (a collector sends 32 by default) and the most a reader accepts.
inline constexpr int kDefaultLabelledChunk = 32;
inline constexpr int kMaxLabelledChunk = 64;

enum class EpisodeMode : uint32_t { kExplore = 0, kEval = 1 };
enum class JobKind : uint32_t { kSpecialist = 0, kDagger = 1, kEval = 2 };
enum class WorkerRole : uint32_t { kLearner = 0, kActor = 1, kCollector = 2, kEvaluator = 3 };
enum class JobOutcome : uint32_t { kSucceeded = 0, kFailed = 1, kCancelled = 2, kReleased = 3, kBelowTarget = 4 };

// ---- field lists: F(C++ type, name), in IDL order -------------------------------------------

#define PIANOLA_FIELDS_Note(F) F(uint8_t, pitch) F(uint8_t, velocity) F(double, onset_s) F(double, offset_s)
#define PIANOLA_FIELDS_SustainEvent(F) F(double, time_s) F(uint8_t, value)
#define PIANOLA_FIELDS_Song(F) \
  F(std::string, song_id)      \
  F(std::string, title)        \
  F(std::string, source) F(std::vector<Note>, notes) F(std::vector<SustainEvent>, sustain) F(double, stretch)
#define PIANOLA_FIELDS_Clip(F) F(std::string, song_id) F(uint32_t, index) F(uint32_t, start_step) F(uint32_t, num_steps)
#define PIANOLA_FIELDS_Transition(F) \
  F(std::string, job_id)             \
  F(std::string, actor_id)           \
  F(uint64_t, episode)               \
  F(uint32_t, clip_index)            \
  F(uint32_t, step)                  \
  F(uint64_t, policy_version)        \
  F(std::vector<float>, state)       \
  F(std::vector<float>, action) F(float, reward) F(std::vector<float>, next_state) F(bool, terminal) F(bool, truncated)
#define PIANOLA_FIELDS_TransitionBatch(F) \
  F(std::string, job_id) F(std::string, actor_id) F(std::vector<Transition>, transitions)
#define PIANOLA_FIELDS_RewardTerms(F) \
  F(float, key_press) F(float, sustain) F(float, collision) F(float, energy) F(float, fingering)
#define PIANOLA_FIELDS_EpisodeStats(F) \
  F(std::string, job_id)               \
  F(std::string, actor_id)             \
  F(uint64_t, episode)                 \
  F(uint32_t, clip_index)              \
  F(uint64_t, policy_version)          \
  F(EpisodeMode, mode)                 \
  F(uint32_t, steps)                   \
  F(float, episode_return)             \
  F(float, f1) F(float, precision) F(float, recall) F(float, sustain_f1) F(RewardTerms, terms) F(double, wall_s)
#define PIANOLA_FIELDS_Tensor(F) F(std::string, name) F(std::vector<uint32_t>, shape) F(std::vector<float>, values)
#define PIANOLA_FIELDS_PolicyWeights(F) \
  F(std::string, job_id)                \
  F(uint64_t, version)                  \
  F(uint64_t, learner_steps) F(uint64_t, env_steps) F(std::string, architecture) F(std::vector<Tensor>, tensors)
#define PIANOLA_FIELDS_CheckpointManifest(F) \
  F(std::string, job_id)                     \
  F(uint64_t, version)                       \
  F(uint64_t, total_bytes)                   \
  F(uint32_t, chunk_bytes)                   \
  F(uint32_t, num_chunks)                    \
  F(std::string, sha256)                     \
  F(std::vector<std::string>, chunk_sha256)  \
  F(uint64_t, learner_steps) F(uint64_t, env_steps) F(double, created_unix_s) F(std::string, origin)
#define PIANOLA_FIELDS_CheckpointChunk(F) \
  F(std::string, job_id) F(uint64_t, version) F(uint32_t, index) F(std::vector<uint8_t>, data)
#define PIANOLA_FIELDS_LeaseRequest(F) \
  F(std::string, request_id)           \
  F(std::string, worker_id) F(WorkerRole, role) F(std::vector<JobKind>, kinds) F(uint32_t, slots) F(std::string, host)
#define PIANOLA_FIELDS_LeaseGrant(F) \
  F(std::string, request_id)         \
  F(std::string, worker_id)          \
  F(std::string, lease_id)           \
  F(std::string, job_id)             \
  F(JobKind, kind)                   \
  F(WorkerRole, role)                \
  F(Song, song_spec)                 \
  F(Clip, clip_spec)                 \
  F(uint64_t, seed) F(std::string, config) F(uint64_t, resume_checkpoint_version) F(double, lease_timeout_s)
#define PIANOLA_FIELDS_JobSpec(F) \
  F(std::string, job_id)          \
  F(JobKind, kind)                \
  F(Song, song_spec)              \
  F(Clip, clip_spec)              \
  F(uint64_t, seed)               \
  F(std::string, config)          \
  F(uint32_t, max_policy_lag) F(std::string, owner) F(uint32_t, state_dim) F(uint32_t, action_dim)
#define PIANOLA_FIELDS_LeaseProgress(F) \
  F(std::string, lease_id)              \
  F(std::string, job_id) F(uint64_t, env_steps) F(float, best_f1) F(uint64_t, checkpoint_version)
#define PIANOLA_FIELDS_Heartbeat(F) \
  F(std::string, worker_id)         \
  F(WorkerRole, role) F(std::vector<LeaseProgress>, leases) F(double, unix_s) F(std::string, host)
#define PIANOLA_FIELDS_LeaseRevocation(F) \
  F(std::string, worker_id) F(std::string, lease_id) F(std::string, job_id) F(std::string, reason)
#define PIANOLA_FIELDS_JobResult(F) \
  F(std::string, lease_id)          \
  F(std::string, job_id)            \
  F(std::string, worker_id)         \
  F(JobOutcome, outcome)            \
  F(std::string, reason) F(float, final_f1) F(uint64_t, env_steps) F(uint64_t, checkpoint_version)
#define PIANOLA_FIELDS_QueueSubmission(F) \
  F(std::string, request_id)              \
  F(std::string, client)                  \
  F(JobKind, kind)                        \
  F(int32_t, priority)                    \
  F(float, target_f1) F(uint64_t, step_budget) F(std::vector<Song>, songs) F(bool, collect) F(std::string, config)
#define PIANOLA_FIELDS_SongRejection(F) F(std::string, source) F(std::string, reason)
#define PIANOLA_FIELDS_SubmissionReply(F) \
  F(std::string, request_id)              \
  F(std::string, queue_id)                \
  F(uint32_t, songs_accepted) F(uint32_t, jobs_created) F(std::vector<SongRejection>, rejected) F(std::string, error)
#define PIANOLA_FIELDS_ControlRequest(F) \
  F(std::string, request_id) F(std::string, client) F(std::string, verb) F(std::string, target)
#define PIANOLA_FIELDS_ControlReply(F) \
  F(std::string, request_id) F(bool, ok) F(std::string, error) F(std::string, body_json)
#define PIANOLA_FIELDS_LearnerTelemetry(F)                                                                            \
  F(std::string, job_id)                                                                                              \
  F(std::string, learner_id)                                                                                          \
  F(uint64_t, learner_steps)                                                                                          \
  F(uint64_t, env_steps)                                                                                              \
  F(uint64_t, replay_size)                                                                                            \
  F(float, updates_per_s)                                                                                             \
  F(float, critic_loss)                                                                                               \
  F(float, actor_loss)                                                                                                \
  F(float, temperature) F(float, q_mean) F(float, eval_f1) F(float, policy_lag) F(float, idle_fraction)               \
      F(uint64_t, dropped_samples) F(double, unix_s) F(float, updates_per_insert) F(float, target_updates_per_insert) \
          F(bool, held) F(bool, dagger) F(uint64_t, trajectories) F(uint64_t, expert_trajectories)                    \
              F(uint64_t, trajectories_recorded) F(float, student_return) F(float, target_return)                     \
                  F(float, student_eval_f1) F(float, target_eval_f1) F(float, expert_f1)
#define PIANOLA_FIELDS_JobFailure(F) \
  F(std::string, job_id) F(std::string, worker_id) F(std::string, reason) F(double, unix_s)
#define PIANOLA_FIELDS_SchedulerTelemetry(F)                                                                          \
  F(std::string, scheduler_id)                                                                                        \
  F(uint32_t, queues)                                                                                                 \
  F(uint32_t, queued)                                                                                                 \
  F(uint32_t, leased)                                                                                                 \
  F(uint32_t, succeeded)                                                                                              \
  F(uint32_t, failed)                                                                                                 \
  F(uint32_t, cancelled)                                                                                              \
  F(uint32_t, workers)                                                                                                \
  F(uint32_t, actors) F(uint64_t, requests_handled) F(uint64_t, grants) F(uint64_t, expirations) F(uint64_t, refused) \
      F(std::vector<JobFailure>, recent_failures) F(double, unix_s) F(uint32_t, below_target) F(uint32_t, skipped)    \
          F(uint32_t, collectors)
#define PIANOLA_FIELDS_ActorTelemetry(F) \
  F(std::string, actor_id)               \
  F(std::string, job_id)                 \
  F(std::string, host)                   \
  F(uint64_t, policy_version)            \
  F(uint64_t, env_steps)                 \
  F(float, steps_per_s) F(float, inference_ms) F(uint64_t, episodes) F(double, unix_s) F(float, credit_wait_fraction)
#define PIANOLA_FIELDS_InsertCredit(F) \
  F(std::string, job_id)               \
  F(std::string, learner_id)           \
  F(uint64_t, inserts)                 \
  F(uint64_t, insert_limit)            \
  F(uint64_t, updates)                 \
  F(float, updates_per_insert)         \
  F(float, achieved_updates_per_insert) F(float, learner_idle) F(uint32_t, actors) F(bool, held) F(double, unix_s)

#define PIANOLA_FIELDS_LabelledSteps(F) \
  F(std::string, job_id)                \
  F(std::string, collector_id)          \
  F(std::string, trajectory_id)         \
  F(uint64_t, seed)                     \
  F(uint32_t, round)                    \
  F(bool, expert_acted)                 \
  F(uint64_t, policy_version)           \
  F(uint32_t, clip_index)               \
  F(uint32_t, first_step)               \
  F(uint32_t, num_steps)                \
  F(std::vector<float>, states)         \
  F(std::vector<float>, expert_actions) \
  F(std::vector<float>, actions)        \
  F(std::vector<float>, rewards)        \
  F(std::vector<float>, step_f1)        \
  F(bool, resent)                       \
  F(bool, last)                         \
  F(bool, terminal)                     \
  F(uint32_t, total_steps)              \
  F(double, episode_return)             \
  F(float, f1) F(float, expert_f1) F(std::string, expert_job) F(uint64_t, expert_version) F(std::string, expert_sha256)
#define PIANOLA_FIELDS_ExpertVerdict(F) \
  F(std::string, job_id)                \
  F(std::string, collector_id)          \
  F(std::string, expert_job)            \
  F(uint64_t, expert_version)           \
  F(float, expert_f1) F(float, min_expert_f1) F(bool, accepted) F(std::string, reason) F(double, unix_s)
#define PIANOLA_FIELDS_DatasetAck(F) \
  F(std::string, job_id)             \
  F(std::string, recorder_id)        \
  F(std::vector<std::string>, trajectory_ids) F(uint64_t, trajectories) F(uint64_t, steps) F(double, unix_s)

// Every struct of the schema, in dependency order. M(Type) is expanded once per type.
#define PIANOLA_MESSAGE_TYPES(M)                                                                                       \
  M(Note)                                                                                                              \
  M(SustainEvent)                                                                                                      \
  M(Song)                                                                                                              \
  M(Clip)                                                                                                              \
  M(Transition)                                                                                                        \
  M(TransitionBatch)                                                                                                   \
  M(RewardTerms)                                                                                                       \
  M(EpisodeStats)                                                                                                      \
  M(Tensor) M(PolicyWeights) M(CheckpointManifest) M(CheckpointChunk) M(LeaseRequest) M(LeaseGrant) M(JobSpec)         \
      M(LeaseProgress) M(Heartbeat) M(LeaseRevocation) M(JobResult) M(QueueSubmission) M(SongRejection)                \
          M(SubmissionReply) M(ControlRequest) M(ControlReply) M(LearnerTelemetry) M(JobFailure) M(SchedulerTelemetry) \
              M(ActorTelemetry) M(InsertCredit) M(LabelledSteps) M(ExpertVerdict) M(DatasetAck)

#define PIANOLA_DECLARE_FIELD(type, name) type name{};
#define PIANOLA_DECLARE_STRUCT(T)                                                        \
  struct T {                                                                             \
    PIANOLA_FIELDS_##T(PIANOLA_DECLARE_FIELD) bool operator==(const T&) const = default; \
  };
PIANOLA_MESSAGE_TYPES(PIANOLA_DECLARE_STRUCT)
#undef PIANOLA_DECLARE_STRUCT
#undef PIANOLA_DECLARE_FIELD

// A runtime tag for each message type, used where the bus erases types.
enum class TypeId : uint32_t {
#define PIANOLA_TYPE_ID(T) k##T,
  PIANOLA_MESSAGE_TYPES(PIANOLA_TYPE_ID)
#undef PIANOLA_TYPE_ID
      kCount
};

template <class T>
struct TypeTraits;
#define PIANOLA_TYPE_TRAITS(T)                  \
  template <>                                   \
  struct TypeTraits<T> {                        \
    static constexpr TypeId kId = TypeId::k##T; \
    static constexpr const char* kName = #T;    \
  };
PIANOLA_MESSAGE_TYPES(PIANOLA_TYPE_TRAITS)
#undef PIANOLA_TYPE_TRAITS

// Lower-case names of the enums, for logs, status and the monitor.
inline const char* role_name(WorkerRole r) {
  switch (r) {
    case WorkerRole::kLearner:
      return "learner";
    case WorkerRole::kActor:
      return "actor";
    case WorkerRole::kCollector:
      return "collector";
    case WorkerRole::kEvaluator:
      return "evaluator";
  }
  return "unknown";
}
inline const char* kind_name(JobKind k) {
  switch (k) {
    case JobKind::kSpecialist:
      return "specialist";
    case JobKind::kDagger:
      return "dagger";
    case JobKind::kEval:
      return "eval";
  }
  return "unknown";
}
inline const char* outcome_name(JobOutcome o) {
  switch (o) {
    case JobOutcome::kSucceeded:
      return "succeeded";
    case JobOutcome::kFailed:
      return "failed";
    case JobOutcome::kCancelled:
      return "cancelled";
    case JobOutcome::kReleased:
      return "released";
    case JobOutcome::kBelowTarget:
      return "below_target";
  }
  return "unknown";
}

// "Transition" for TypeId::kTransition.
const char* type_name(TypeId id);
// The DDS type name both vendors register, e.g. "pianola::wire::Transition".
std::string wire_type_name(TypeId id);

}  // namespace pianola
