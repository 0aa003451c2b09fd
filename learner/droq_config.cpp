#include "learner/droq_config.h"

#include <cmath>
#include <utility>
#include <vector>

#include "common/config.h"

namespace pianola::learner {
namespace {

// One line per field: its key, type and bounds (common/config.h). Adding a field to DroqConfig means
// adding one line here. Sizes are bounded above so that a typo fails here rather than in an
// allocation: the replay ring reserves capacity x (2 x 165 + 39 + 1) floats plus 5 bytes, about
// 1.5 KB per transition (learner/replay.h), so 1e8 transitions is some 150 GB of address space.
config::Table<DroqConfig> make_table() {
  using C = DroqConfig;
  using config::above;
  using config::at_least;
  using config::bool_field;
  using config::closed;
  using config::double_field;
  using config::finite;
  using config::half_open;
  using config::int_field;
  using config::open_closed;
  std::vector<config::Field<C>> fields = {
      int_field<C>("droq.hidden", &C::hidden, 1, 65536),
      int_field<C>("droq.layers", &C::layers, 1, 64),
      double_field<C>("droq.dropout", &C::dropout, half_open(0, 1)),
      bool_field<C>("droq.layer_norm", &C::layer_norm),
      int_field<C>("droq.num_critics", &C::num_critics, 1, 64),
      double_field<C>("droq.lr", &C::lr, above(0)),
      double_field<C>("droq.adam_beta1", &C::adam_beta1, half_open(0, 1)),
      double_field<C>("droq.adam_beta2", &C::adam_beta2, half_open(0, 1)),
      double_field<C>("droq.adam_eps", &C::adam_eps, above(0)),
      double_field<C>("droq.weight_decay", &C::weight_decay, at_least(0)),
      int_field<C>("droq.batch_size", &C::batch_size, 1, 65536),
      double_field<C>("droq.discount", &C::discount, closed(0, 1)),
      double_field<C>("droq.tau", &C::tau, open_closed(0, 1)),
      double_field<C>("droq.init_temperature", &C::init_temperature, above(0)),
      double_field<C>("droq.target_entropy_per_action", &C::target_entropy_per_action, finite()),
      double_field<C>("droq.log_std_min", &C::log_std_min, finite()),
      double_field<C>("droq.log_std_max", &C::log_std_max, finite()),
      int_field<C>("droq.warmup_steps", &C::warmup_steps, 0, 1000000000),
      int_field<C>("droq.replay_capacity", &C::replay_capacity, 1, 100000000),
      double_field<C>("droq.updates_per_step", &C::updates_per_step, above(0)),
      int_field<C>("droq.threads", &C::threads, 1, 1024),
      bool_field<C>("droq.cuda", &C::cuda),
  };
  return config::Table<C>({"droq."}, std::move(fields));
}

const config::Table<DroqConfig>& table() {
  static const config::Table<DroqConfig> kTable = make_table();
  return kTable;
}

}  // namespace

std::map<std::string, std::string> DroqConfig::to_key_values() const { return table().to_key_values(*this); }

Result<DroqConfig> DroqConfig::from_key_values(const std::map<std::string, std::string>& kv) {
  DroqConfig c;
  PIANOLA_RETURN_IF_ERROR(table().apply(kv, c));
  PIANOLA_RETURN_IF_ERROR(c.validate());
  return c;
}

Status DroqConfig::validate() const {
  PIANOLA_RETURN_IF_ERROR(table().check(*this));
  if (!(log_std_max > log_std_min)) {
    return invalid_argument(
        "droq.log_std_max = " + config::format_double(log_std_max, config::DoubleFormat::kShortest) +
        " is out of range: expected more than droq.log_std_min (" +
        config::format_double(log_std_min, config::DoubleFormat::kShortest) + ")");
  }
  return {};
}

}  // namespace pianola::learner
