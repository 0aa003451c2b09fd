// No libtorch here: DroqAgent keeps it behind learner/droq.h.
#include "learner/droq_algorithm.h"

#include <utility>

#include "common/policy/policy.h"
#include "learner/droq.h"

namespace pianola::learner {
namespace {

class DroqAlgorithm final : public Algorithm {
 public:
  DroqAlgorithm(const DroqConfig& config, const JobDims& dims, uint64_t seed)
      : Algorithm("droq", dims), agent_(config, dims.obs_dim, dims.act_dim, seed) {}

 private:
  DataNeeds do_data_needs() const override {
    const DroqConfig& c = agent_.config();
    DataNeeds n;
    n.source = DataNeeds::Source::kReplayTransitions;
    n.batch_size = c.batch_size;
    n.updates_per_step = c.updates_per_step;
    n.warmup_steps = c.warmup_steps;
    n.replay_capacity = c.replay_capacity;
    return n;
  }

  std::vector<Stat> do_update(const Batch& batch) override {
    const UpdateStats s = agent_.update(batch);
    return {
        {"critic_loss", s.critic_loss, Stat::Reduce::kMean},
        {"actor_loss", s.actor_loss, Stat::Reduce::kMean},
        {"q_mean", s.q_mean, Stat::Reduce::kMean},
        {"temperature", s.temperature, Stat::Reduce::kLast},
        {"temperature_loss", s.temperature_loss, Stat::Reduce::kMean},
        {"entropy", s.entropy, Stat::Reduce::kMean},
    };
  }

  uint64_t do_updates() const override { return agent_.updates(); }
  PolicyTensors do_policy() const override { return {policy::kArchitecture, agent_.policy_tensors()}; }
  Archive do_save_state() const override { return agent_.save_state(); }
  Status do_load_state(const Archive& archive) override { return agent_.load_state(archive); }
  std::map<std::string, std::string> do_effective_config() const override { return agent_.config().to_key_values(); }
  std::string do_device() const override { return agent_.device(); }

  DroqAgent agent_;
};

}  // namespace

Result<std::unique_ptr<Algorithm>> make_droq(const std::map<std::string, std::string>& config, const JobDims& dims,
                                             uint64_t seed) {
  auto c = DroqConfig::from_key_values(config);
  if (!c.ok()) return c.status();
  PIANOLA_RETURN_IF_ERROR(c->validate());
  return std::unique_ptr<Algorithm>(std::make_unique<DroqAlgorithm>(*c, dims, seed));
}

}  // namespace pianola::learner
