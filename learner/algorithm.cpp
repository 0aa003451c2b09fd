#include "learner/algorithm.h"

#include <utility>

namespace pianola::learner {

Algorithm::Algorithm(std::string name, JobDims dims) : name_(std::move(name)), dims_(dims) {
  PIANOLA_CHECK(!name_.empty(), "an algorithm needs its registry name");
  PIANOLA_CHECK(dims_.obs_dim > 0 && dims_.act_dim > 0, "an algorithm needs positive observation and action sizes");
}

Algorithm::~Algorithm() = default;

DataNeeds Algorithm::data_needs() const {
  const DataNeeds n = do_data_needs();
  PIANOLA_CHECK(n.batch_size >= 1 && n.updates_per_step > 0 && n.warmup_steps >= 0 && n.replay_capacity >= 1,
                "an algorithm's data needs are out of range (its config validation missed it)");
  return n;
}

std::vector<Stat> Algorithm::update(const Batch& batch) {
  PIANOLA_CHECK(batch.size > 0, "update on an empty batch");
  PIANOLA_CHECK(batch.obs_dim == dims_.obs_dim && batch.act_dim == dims_.act_dim,
                "the batch's sizes do not match the algorithm's");
  return do_update(batch);
}

PolicyTensors Algorithm::policy() const {
  PolicyTensors p = do_policy();
  PIANOLA_CHECK(!p.architecture.empty(), "a published policy needs an architecture name");
  return p;
}

Archive Algorithm::save_state() const {
  Archive a = do_save_state();
  a.metadata[kAlgorithmKey] = name_;
  return a;
}

Status Algorithm::load_state(const Archive& archive) {
  if (auto it = archive.metadata.find(kAlgorithmKey); it != archive.metadata.end() && it->second != name_) {
    return invalid_argument("the checkpoint was written by learning algorithm '" + it->second +
                            "', this learner runs '" + name_ + "': set " + kAlgorithmKey + " = " + it->second +
                            " to continue it, or train into another checkpoint directory");
  }
  return do_load_state(archive);
}

}  // namespace pianola::learner
