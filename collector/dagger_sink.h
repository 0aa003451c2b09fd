// The DAgger collector's side of an actor (RP1M++, ../shared/reference/omnipianist-facts.md §2):
// an actors/worker EpisodeSink that holds the clip's expert, relabels every state the acting
// policy visits with the expert's mean action, and publishes LabelledSteps for the student's
// learner (which trains on them by behaviour cloning: learner.algorithm = bc) and for the recorder
// (`pianola dataset record`, which writes the dataset and acknowledges).
//
// - The expert is the finished specialist named by the job's `dagger.expert_job`, pulled over DDS
//   as its newest checkpoint (verified chunk by chunk and whole by SHA-256; no shared filesystem)
//   and loaded through the policy registry. Before collecting, the collector evaluates it once on
//   the clip (its mean action: deterministic): an expert below `dagger.min_expert_f1` is refused
//   and the job fails with that reason, as does a checkpoint that does not decode or load: the
//   collector tells the job's learner in an ExpertVerdict (pianola/dagger/verdicts), which ends
//   the job as failed with the reason.
// - Warm-up (the student has not trained: its weights carry 0 updates): the expert acts, sampling
//   from its policy, so warm-up trajectories differ; afterwards the student always acts (sampled;
//   no beta mixing), one weights version per episode.
// - Every finished trajectory is kept until a DatasetAck names it, and sent again
//   (resent = true) every `dagger.resend_s` until then: a recorder restarted after a crash gets
//   everything. Kill the collector and only its unacknowledged trajectories (normally the one in
//   flight) are lost.
//
// Its settings are the job's dagger.* keys (common/dagger_config.h).
#pragma once

#include <chrono>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "actors/worker/sink.h"
#include "common/dagger_config.h"
#include "common/dds/bus.h"
#include "common/log.h"
#include "common/messages.h"
#include "common/policy/interface.h"
#include "common/status.h"

namespace pianola::collector {

// What the collector learnt of its expert (for logs and telemetry).
struct ExpertInfo {
  std::string job_id;
  uint64_t version = 0;
  std::string sha256;
  float f1 = 0;  // the collector's own evaluation on the clip
  double episode_return = 0;
};

class DaggerSink final : public actor::EpisodeSink {
 public:
  explicit DaggerSink(std::string collector_id);
  ~DaggerSink() override;

  Status open(Bus& bus, const JobSpec& spec, env::PianoEnv& env,
              std::shared_ptr<const music::NoteTrajectory> clip) override;
  bool warming_up(uint64_t learner_steps) const override { return learner_steps == 0; }
  void warmup_action(std::span<const float> obs, std::mt19937_64& rng, std::span<float> action) override;
  void begin_episode(const actor::EpisodeStart& start) override;
  void add(const rollout::StepView& step) override;
  size_t flush() override;
  size_t pending() const override { return chunk_.num_steps; }
  void end_episode(const rollout::EpisodeResult& result) override;
  int matched_readers() const override { return pub_.matched_readers(); }
  void poll() override;

  // open() with the expert given instead of pulled and evaluated (benchmarks, tests): `info` is
  // taken as the expert's identity and F1.
  Status open_with_expert(Bus& bus, const JobSpec& spec, env::PianoEnv& env,
                          std::shared_ptr<const music::NoteTrajectory> clip, std::unique_ptr<policy::Policy> expert,
                          const ExpertInfo& info);

  const ExpertInfo& expert() const { return expert_; }
  // Trajectories finished and not yet acknowledged by a recorder.
  size_t unacked() const;

 private:
  Status configure(const JobSpec& spec, env::PianoEnv& env, std::shared_ptr<const music::NoteTrajectory> clip);
  Status open_endpoints(Bus& bus);
  Status load_expert(Bus& bus, const JobSpec& spec);
  Status evaluate_expert(env::PianoEnv& env);
  Status follow_acks(Bus& bus);
  void send_verdict(const Status& st);
  void on_ack(const DatasetAck& ack);
  void start_chunk();
  void send(LabelledSteps& chunk);

  const std::string collector_id_;
  DaggerConfig settings_;
  JobSpec spec_;
  env::PianoEnv* env_ = nullptr;
  std::shared_ptr<const music::NoteTrajectory> clip_;
  std::unique_ptr<policy::Policy> expert_policy_;
  ExpertInfo expert_;
  std::vector<float> label_, next_state_;
  double return_sum_ = 0, f1_sum_ = 0;  // the episode's so far

  actor::EpisodeStart episode_;
  LabelledSteps chunk_;                    // the chunk being filled
  std::vector<LabelledSteps> trajectory_;  // the episode's chunks so far (kept for resending)
  struct Unacked {
    std::string id;
    std::vector<LabelledSteps> chunks;
    std::chrono::steady_clock::time_point sent;
  };
  mutable std::mutex unacked_mu_;  // the ack callback erases, the stepping thread adds and resends
  std::deque<Unacked> unacked_;
  LogRateLimiter dropped_log_;

  Publisher<LabelledSteps> pub_;
  Publisher<ExpertVerdict> verdict_pub_;
  Subscription ack_sub_;  // last: its callback uses the members above
};

}  // namespace pianola::collector
