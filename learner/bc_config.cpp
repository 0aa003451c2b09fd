#include "learner/bc_config.h"

#include <utility>
#include <vector>

#include "common/config.h"

namespace pianola::learner {
namespace {

// One line per field (common/config.h); bounds as DroQ's table (learner/droq_config.cpp).
config::Table<BcConfig> make_table() {
  using C = BcConfig;
  using config::above;
  using config::at_least;
  using config::double_field;
  using config::finite;
  using config::half_open;
  using config::int_field;
  const config::Range open_unit{0, 1, true, true, false};  // (0, 1)
  std::vector<config::Field<C>> fields = {
      int_field<C>("bc.hidden", &C::hidden, 1, 65536),
      int_field<C>("bc.layers", &C::layers, 1, 64),
      double_field<C>("bc.lr", &C::lr, above(0)),
      double_field<C>("bc.adam_beta1", &C::adam_beta1, half_open(0, 1)),
      double_field<C>("bc.adam_beta2", &C::adam_beta2, half_open(0, 1)),
      double_field<C>("bc.adam_eps", &C::adam_eps, above(0)),
      double_field<C>("bc.weight_decay", &C::weight_decay, at_least(0)),
      int_field<C>("bc.batch_size", &C::batch_size, 1, 65536),
      double_field<C>("bc.updates_per_step", &C::updates_per_step, above(0)),
      int_field<C>("bc.warmup_steps", &C::warmup_steps, 0, 1000000000),
      int_field<C>("bc.replay_capacity", &C::replay_capacity, 1, 100000000),
      double_field<C>("bc.log_std_min", &C::log_std_min, finite()),
      double_field<C>("bc.log_std_max", &C::log_std_max, finite()),
      double_field<C>("bc.label_clip", &C::label_clip, open_unit),
      int_field<C>("bc.threads", &C::threads, 1, 1024),
  };
  return config::Table<C>({"bc."}, std::move(fields));
}

const config::Table<BcConfig>& table() {
  static const config::Table<BcConfig> kTable = make_table();
  return kTable;
}

}  // namespace

std::map<std::string, std::string> BcConfig::to_key_values() const { return table().to_key_values(*this); }

Result<BcConfig> BcConfig::from_key_values(const std::map<std::string, std::string>& kv) {
  BcConfig c;
  PIANOLA_RETURN_IF_ERROR(table().apply(kv, c));
  PIANOLA_RETURN_IF_ERROR(c.validate());
  return c;
}

Status BcConfig::validate() const {
  PIANOLA_RETURN_IF_ERROR(table().check(*this));
  if (!(log_std_max > log_std_min)) {
    return invalid_argument("bc.log_std_max = " + config::format_double(log_std_max, config::DoubleFormat::kShortest) +
                            " is out of range: expected more than bc.log_std_min (" +
                            config::format_double(log_std_min, config::DoubleFormat::kShortest) + ")");
  }
  return {};
}

}  // namespace pianola::learner
