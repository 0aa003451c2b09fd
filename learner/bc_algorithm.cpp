// No libtorch here: BcStudent keeps it behind learner/bc.h.
#include "learner/bc_algorithm.h"

#include <utility>

#include "common/policy/policy.h"
#include "learner/bc.h"

namespace pianola::learner {
namespace {

class BcAlgorithm final : public Algorithm {
 public:
  BcAlgorithm(const BcConfig& config, const JobDims& dims, uint64_t seed)
      : Algorithm("bc", dims), student_(config, dims.obs_dim, dims.act_dim, seed) {}

 private:
  DataNeeds do_data_needs() const override {
    const BcConfig& c = student_.config();
    DataNeeds n;
    n.source = DataNeeds::Source::kReplayTransitions;
    n.batch_size = c.batch_size;
    n.updates_per_step = c.updates_per_step;
    n.warmup_steps = c.warmup_steps;
    n.replay_capacity = c.replay_capacity;
    return n;
  }

  std::vector<Stat> do_update(const Batch& batch) override {
    const BcStats s = student_.update(batch);
    return {
        {"bc_nll", s.nll, Stat::Reduce::kMean},
        {"bc_action_mse", s.action_mse, Stat::Reduce::kMean},
        {"bc_log_std_mean", s.log_std_mean, Stat::Reduce::kMean},
    };
  }

  uint64_t do_updates() const override { return student_.updates(); }
  PolicyTensors do_policy() const override { return {policy::kArchitecture, student_.policy_tensors()}; }
  Archive do_save_state() const override { return student_.save_state(); }
  Status do_load_state(const Archive& archive) override { return student_.load_state(archive); }
  std::map<std::string, std::string> do_effective_config() const override { return student_.config().to_key_values(); }
  std::string do_device() const override { return "cpu"; }

  BcStudent student_;
};

}  // namespace

Result<std::unique_ptr<Algorithm>> make_bc(const std::map<std::string, std::string>& config, const JobDims& dims,
                                           uint64_t seed) {
  auto c = BcConfig::from_key_values(config);
  if (!c.ok()) return c.status();
  return std::unique_ptr<Algorithm>(std::make_unique<BcAlgorithm>(*c, dims, seed));
}

}  // namespace pianola::learner
