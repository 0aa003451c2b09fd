// The component tables on common/config.h: EnvSettings (actors/env/config.h), DroqConfig
// (learner/droq_config.h) and BcConfig (learner/bc_config.h), the last two built without libtorch as
// pianola_droq_config. Their text is pinned byte for
// byte (checkpoints and job configs written before the port must read back the same), and the strict
// rules apply to their keys.
#include <string>

#include <gtest/gtest.h>

#include "actors/env/config.h"
#include "learner/bc_config.h"
#include "learner/droq_config.h"

namespace pianola {
namespace {

using KeyValues = std::map<std::string, std::string>;

std::string env_error(const KeyValues& kv) {
  auto r = env::EnvSettings::from_key_values(kv);
  if (r.ok()) return "";
  EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
  return r.status().message();
}

std::string droq_error(const KeyValues& kv) {
  auto r = learner::DroqConfig::from_key_values(kv);
  if (r.ok()) return "";
  EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
  return r.status().message();
}

// What EnvSettings{}.to_key_values() gave before the port (doubles as printf "%.17g").
const KeyValues kEnvDefaults = {
    {"scene.hand", "shadow_e3m5"},
    {"scene.hand_collisions", "true"},
    {"task.energy_coef", "0.0050000000000000001"},
    {"task.forearm_weight", "0.5"},
    {"task.gravity_compensation", "true"},
    {"task.ot_delta", "0.01"},
    {"task.ot_margin", "0.10000000000000001"},
    {"task.reward", "ot"},
    {"task.wrong_press_termination", "false"},
};

// What DroqConfig{}.to_key_values() gave before the port (doubles in their shortest form).
const KeyValues kDroqDefaults = {
    {"droq.adam_beta1", "0.9"},
    {"droq.adam_beta2", "0.999"},
    {"droq.adam_eps", "1e-08"},
    {"droq.batch_size", "256"},
    {"droq.cuda", "false"},
    {"droq.discount", "0.88"},
    {"droq.dropout", "0.01"},
    {"droq.hidden", "256"},
    {"droq.init_temperature", "1"},
    {"droq.layer_norm", "true"},
    {"droq.layers", "3"},
    {"droq.log_std_max", "2"},
    {"droq.log_std_min", "-20"},
    {"droq.lr", "3e-04"},
    {"droq.num_critics", "2"},
    {"droq.replay_capacity", "1000000"},
    {"droq.target_entropy_per_action", "-0.5"},
    {"droq.tau", "0.005"},
    {"droq.threads", "1"},
    {"droq.updates_per_step", "0.1"},
    {"droq.warmup_steps", "5000"},
    {"droq.weight_decay", "0"},
};

TEST(EnvSettingsTable, TextIsByteIdenticalAndReadsBack) {
  EXPECT_EQ(env::EnvSettings().to_key_values(), kEnvDefaults);
  // A checkpoint's metadata: the effective config among other keys, which are not the env's.
  KeyValues checkpoint = kEnvDefaults;
  checkpoint.insert(kDroqDefaults.begin(), kDroqDefaults.end());
  checkpoint.insert({{"job_id", "j1"}, {"env_steps", "1000"}, {"policy.architecture", "mlp"}});
  checkpoint["task.reward"] = "none";
  checkpoint["task.energy_coef"] = "0.02";
  auto s = env::EnvSettings::from_key_values(checkpoint);
  ASSERT_TRUE(s.ok()) << s.status().message();
  EXPECT_EQ(s->task.fingering, env::FingeringReward::kNone);
  EXPECT_EQ(s->task.energy_coef, 0.02);
  EXPECT_EQ(s->task.ot_margin, 0.1);
  EXPECT_EQ(s->to_key_values().at("task.reward"), "none");
  EXPECT_EQ(s->to_key_values().at("task.energy_coef"), "0.02");
}

TEST(EnvSettingsTable, StrictValues) {
  EXPECT_EQ(env_error({{"task.energy_coef", "inf"}}),
            "config key 'task.energy_coef' = 'inf': expected a finite decimal number >= 0");
  EXPECT_EQ(env_error({{"scene.hand", " x"}}), "config key 'scene.hand' = ' x': expected one of shadow_e3m5");
  EXPECT_EQ(env_error({{"scene.hand", "shadow"}}), "config key 'scene.hand' = 'shadow': expected one of shadow_e3m5");
  EXPECT_EQ(env_error({{"task.reward", "OT"}}), "config key 'task.reward' = 'OT': expected one of ot, none");
  // Bools were also 1/0 before the port; now true/false only, as everywhere.
  EXPECT_EQ(env_error({{"task.gravity_compensation", "1"}}),
            "config key 'task.gravity_compensation' = '1': expected true or false");
  EXPECT_NE(env_error({{"task.ot_delta", "nan"}}), "");
  EXPECT_NE(env_error({{"task.ot_delta", "0x1p-4"}}), "");
  EXPECT_EQ(env_error({{"task.ot_margin", "0"}}),
            "task.ot_margin = 0 is out of range: expected a finite decimal number > 0");
  EXPECT_EQ(env_error({{"task.forearm_weight", "-0.5"}}),
            "task.forearm_weight = -0.5 is out of range: expected a finite decimal number >= 0");
  const std::string unknown = env_error({{"task.energy", "1"}});
  EXPECT_NE(unknown.find("unknown config key 'task.energy' (did you mean 'task.energy_coef'?"), std::string::npos)
      << unknown;
  EXPECT_NE(env_error({{"scene.hand_colisions", "true"}}).find("did you mean 'scene.hand_collisions'?"),
            std::string::npos);
}

TEST(DroqConfigTable, TextIsByteIdentical) {
  EXPECT_EQ(learner::DroqConfig().to_key_values(), kDroqDefaults);
  auto back = learner::DroqConfig::from_key_values(kDroqDefaults);
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->to_key_values(), kDroqDefaults);
}

TEST(DroqConfigTable, SizesHaveUpperBounds) {
  EXPECT_EQ(droq_error({{"droq.replay_capacity", "1e12"}}),
            "config key 'droq.replay_capacity' = '1e12': expected a whole number in [1, 100000000]");
  EXPECT_EQ(droq_error({{"droq.replay_capacity", "1000000000000"}}),
            "droq.replay_capacity = 1000000000000 is out of range: expected a whole number in [1, 100000000]");
  EXPECT_EQ(droq_error({{"droq.replay_capacity", "100000000"}}), "");
  EXPECT_NE(droq_error({{"droq.batch_size", "65537"}}), "");
  EXPECT_NE(droq_error({{"droq.hidden", "65537"}}), "");
  EXPECT_NE(droq_error({{"droq.layers", "65"}}), "");
  EXPECT_NE(droq_error({{"droq.threads", "1025"}}), "");
  EXPECT_NE(droq_error({{"droq.num_critics", "65"}}), "");
  EXPECT_NE(droq_error({{"droq.warmup_steps", "1000000001"}}), "");
  EXPECT_EQ(droq_error({{"droq.warmup_steps", "0"}}), "");
  EXPECT_EQ(droq_error({{"droq.lr", "inf"}}), "config key 'droq.lr' = 'inf': expected a finite decimal number > 0");
  EXPECT_EQ(droq_error({{"droq.lr", "5"}}), "");
  // A config built in code is checked by the same table.
  learner::DroqConfig c;
  c.replay_capacity = 123456789012;
  EXPECT_EQ(c.validate().message(),
            "droq.replay_capacity = 123456789012 is out of range: expected a whole number in [1, 100000000]");
  c = learner::DroqConfig();
  c.log_std_max = -30;
  EXPECT_NE(c.validate().message().find("droq.log_std_max = -30 is out of range"), std::string::npos);
}

// The BC student's keys are checked here, without libtorch, as a job config's are by train and up
// (deploy/fleet/config_checks.cpp): a bad or unknown bc. key is refused naming it; the other
// prefixes are left to their tables.
TEST(BcConfigTable, StrictWithoutLibtorch) {
  auto defaults = learner::BcConfig::from_key_values({{"droq.hidden", "64"}, {"task.reward", "none"}});
  ASSERT_TRUE(defaults.ok()) << defaults.status().message();
  EXPECT_EQ(defaults->to_key_values().at("bc.updates_per_step"), "0.5");
  auto back = learner::BcConfig::from_key_values(defaults->to_key_values());
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->to_key_values(), defaults->to_key_values());
  auto bad = learner::BcConfig::from_key_values({{"bc.label_clip", "1.5"}});
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().message(), "bc.label_clip = 1.5 is out of range: expected a finite decimal number in (0, 1)");
  auto typo = learner::BcConfig::from_key_values({{"bc.label_clipp", "0.9"}});
  ASSERT_FALSE(typo.ok());
  EXPECT_NE(typo.status().message().find("unknown config key 'bc.label_clipp' (did you mean 'bc.label_clip'?"),
            std::string::npos)
      << typo.status().message();
}

}  // namespace
}  // namespace pianola
