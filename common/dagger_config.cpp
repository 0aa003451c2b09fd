#include "common/dagger_config.h"

#include "common/config.h"

namespace pianola {
namespace {

const config::Table<DaggerConfig>& table() {
  using C = DaggerConfig;
  using config::closed;
  static const config::Table<C> kTable(
      {"dagger."},
      {
          config::string_field<C>("dagger.expert_job", &C::expert_job),
          config::double_field<C>("dagger.expert_wait_s", &C::expert_wait_s, closed(0.1, 86400)),
          config::int_field<C>("dagger.max_trajectories", &C::max_trajectories, 1, 100000000),
          config::int_field<C>("dagger.max_unacked", &C::max_unacked, 1, 100000),
          config::double_field<C>("dagger.min_expert_f1", &C::min_expert_f1, closed(0, 1)),
          config::bool_field<C>("dagger.require_recorder", &C::require_recorder),
          config::double_field<C>("dagger.resend_s", &C::resend_s, closed(0.1, 86400)),
          config::double_field<C>("dagger.target_f1_fraction", &C::target_f1_fraction, closed(0, 2)),
          config::double_field<C>("dagger.target_return_fraction", &C::target_return_fraction, closed(0, 10)),
          config::int_field<C>("dagger.warmup_trajectories", &C::warmup_trajectories, 1, 100000),
      });
  return kTable;
}

}  // namespace

std::map<std::string, std::string> DaggerConfig::to_key_values() const { return table().to_key_values(*this); }

Result<DaggerConfig> DaggerConfig::from_key_values(const std::map<std::string, std::string>& kv) {
  DaggerConfig c;
  PIANOLA_RETURN_IF_ERROR(table().apply(kv, c));
  PIANOLA_RETURN_IF_ERROR(table().check(c));
  return c;
}

Status DaggerConfig::require_expert() const {
  if (!expert_job.empty()) return Status::success();
  return invalid_argument(
      "dagger.expert_job is not set: a dagger job names the specialist job whose checkpoint is its expert");
}

}  // namespace pianola
