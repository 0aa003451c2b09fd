#include "actors/env/config.h"

#include <utility>
#include <vector>

#include "actors/env/hands.h"
#include "common/config.h"

namespace pianola::env {
namespace {

using config::DoubleFormat;

// One line per key. Doubles print as "%.17g" (what these keys always printed), so that configs and
// checkpoints written before are byte-identical. The choices come from the registries.
config::Table<EnvSettings> make_table() {
  std::vector<std::string> hands;
  for (const HandSpec& h : hand_registry()) hands.push_back(h.name);
  std::vector<std::pair<std::string, FingeringReward>> rewards;
  for (const RewardVariant& v : reward_variants()) rewards.emplace_back(v.name, v.fingering);
  constexpr DoubleFormat k17 = DoubleFormat::kSignificant17;
  using S = EnvSettings;
  using config::above;
  using config::at_least;
  using config::bool_field;
  using config::double_field;
  using config::enum_field;
  using config::string_field;
  auto scene = [](auto member) { return config::nested(&S::scene, member); };
  auto task = [](auto member) { return config::nested(&S::task, member); };
  return config::Table<S>(
      {"scene.", "task."},
      {
          string_field<S>("scene.hand", scene(&SceneConfig::hand), hands),
          bool_field<S>("scene.hand_collisions", scene(&SceneConfig::hand_collisions)),
          enum_field<S>("task.reward", task(&TaskConfig::fingering), rewards),
          bool_field<S>("task.gravity_compensation", task(&TaskConfig::gravity_compensation)),
          bool_field<S>("task.wrong_press_termination", task(&TaskConfig::wrong_press_termination)),
          double_field<S>("task.energy_coef", task(&TaskConfig::energy_coef), at_least(0), k17),
          double_field<S>("task.ot_delta", task(&TaskConfig::ot_delta), at_least(0), k17),
          double_field<S>("task.ot_margin", task(&TaskConfig::ot_margin), above(0), k17),
          double_field<S>("task.forearm_weight", task(&TaskConfig::forearm_weight), at_least(0), k17),
      });
}

const config::Table<EnvSettings>& table() {
  static const config::Table<EnvSettings> kTable = make_table();
  return kTable;
}

}  // namespace

std::map<std::string, std::string> EnvSettings::to_key_values() const { return table().to_key_values(*this); }

Result<EnvSettings> EnvSettings::from_key_values(const std::map<std::string, std::string>& kv) {
  EnvSettings s;
  PIANOLA_RETURN_IF_ERROR(table().apply(kv, s));
  PIANOLA_RETURN_IF_ERROR(validate(s.task));
  return s;
}

}  // namespace pianola::env
