// A learning algorithm as the learner service runs it (DroQ today; a behaviour-cloning student
// and a flow-matching policy next). The service owns everything around the algorithm (the job
// announcement, the replay feed and its samples-per-insert limiter, weight publishing, checkpoint
// files, telemetry, evaluation tracking, stop conditions); an algorithm only turns batches into
// parameters. Entries are listed in learner/registry.h.
//
// Contract (non-virtual public interface: the public methods check what every algorithm must
// honour and call the private do_* hooks that an algorithm implements):
// - Construction: from the algorithm's own typed config (parsed by its registry factory from the
//   job's key/values) and the job's dimensions, with a seed from which all of its randomness comes
//   (same seed, same batches -> same results on one machine and thread count). Never fails once
//   the config has validated; a factory returns bad config as an invalid_argument Status.
// - data_needs(): fixed for the lifetime of the instance (the service sizes the replay and the
//   limiter from it once).
// - update(batch): one learning step on a non-empty batch of dims() sizes (PIANOLA_CHECK; the
//   service samples data_needs().batch_size rows). Returns named numbers (losses, temperature,
//   ...): finite for finite input. Advances updates() by one.
// - policy(): what actors run: an architecture name they know (common/policy/policy.h) and its
//   tensors, as PolicyWeights carries them. Non-empty architecture, finite values.
// - save_state() / load_state(): everything needed to continue bit for bit (parameters, optimizer
//   state, counters, RNG state) into / from a checkpoint Archive (common/checkpoint/archive.h).
//   save_state() stamps metadata kAlgorithmKey = name(); load_state() refuses an archive stamped
//   with another algorithm's name (archives without the stamp, written before there was a choice,
//   are passed on: the hook checks its own keys). On error load_state changes nothing and names
//   the missing or mismatched key or tensor. The service adds its own keys ("job_id", "version",
//   "policy/..." tensors, ...), which a hook must ignore.
// - effective_config(): the algorithm's settings after defaults, as "key = value" pairs with the
//   algorithm's key prefix (e.g. "droq.hidden"), logged at start and stored with every checkpoint.
// Thread safety: none; one instance is used by one training thread.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/checkpoint/archive.h"
#include "common/messages.h"
#include "common/status.h"
#include "learner/replay.h"

namespace pianola::learner {

// The config key that picks the algorithm (learner/registry.h), and the checkpoint metadata key
// that names the algorithm that wrote a checkpoint.
inline constexpr const char* kAlgorithmKey = "learner.algorithm";

// The sizes of one job's data, fixed for the job.
struct JobDims {
  int obs_dim = 0;  // observation floats: goal window + state (music::kGoalDim + kStateDim)
  int act_dim = 0;  // action floats (kActionDim)
};

// What an algorithm trains on and how fast.
struct DataNeeds {
  enum class Source {
    kReplayTransitions,  // uniform samples from the job's replay buffer of actor transitions
  };
  Source source = Source::kReplayTransitions;
  int batch_size = 256;               // rows per update, >= 1
  double updates_per_step = 1.0;      // updates per inserted transition (UTD ratio), > 0
  int64_t warmup_steps = 5000;        // transitions before the first update of a fresh start, >= 0
  int64_t replay_capacity = 1000000;  // transitions kept, >= 1
};

// One named number of one update, e.g. {"critic_loss", 0.31}. Names are lower_snake_case and the
// same in every update of an algorithm. A telemetry window (learner/telemetry.h) reduces a stat
// over its updates by `reduce`; stats named after a float field of LearnerTelemetry
// (critic_loss, actor_loss, q_mean, temperature) fill that field, the others are logged.
struct Stat {
  enum class Reduce { kMean, kLast };
  std::string name;
  float value = 0;
  Reduce reduce = Reduce::kMean;
};

// The policy an algorithm publishes: what PolicyWeights carries besides the version counters.
struct PolicyTensors {
  std::string architecture;     // e.g. policy::kArchitecture
  std::vector<Tensor> tensors;  // names and shapes as that architecture defines them
};

class Algorithm {
 public:
  virtual ~Algorithm();
  Algorithm(const Algorithm&) = delete;
  Algorithm& operator=(const Algorithm&) = delete;

  // The registry name ("droq").
  const std::string& name() const { return name_; }
  const JobDims& dims() const { return dims_; }

  DataNeeds data_needs() const;
  std::vector<Stat> update(const Batch& batch);
  uint64_t updates() const { return do_updates(); }
  PolicyTensors policy() const;
  Archive save_state() const;
  Status load_state(const Archive& archive);
  std::map<std::string, std::string> effective_config() const { return do_effective_config(); }
  // Where it computes, for logs: "cpu" or "cuda".
  std::string device() const { return do_device(); }

 protected:
  // obs_dim and act_dim > 0 (PIANOLA_CHECK).
  Algorithm(std::string name, JobDims dims);

 private:
  virtual DataNeeds do_data_needs() const = 0;
  virtual std::vector<Stat> do_update(const Batch& batch) = 0;
  virtual uint64_t do_updates() const = 0;
  virtual PolicyTensors do_policy() const = 0;
  virtual Archive do_save_state() const = 0;
  virtual Status do_load_state(const Archive& archive) = 0;
  virtual std::map<std::string, std::string> do_effective_config() const = 0;
  virtual std::string do_device() const = 0;

  const std::string name_;
  const JobDims dims_;
};

}  // namespace pianola::learner
