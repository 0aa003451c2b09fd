#include "actors/env/config.h"

#include <cerrno>
#include <cstdlib>

namespace pianola::env {
namespace {

Result<bool> parse_bool(const std::string& key, const std::string& v) {
  if (v == "true" || v == "1") return true;
  if (v == "false" || v == "0") return false;
  return invalid_argument(key + " = '" + v + "': expected true or false");
}

Result<double> parse_double(const std::string& key, const std::string& v) {
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || end != v.c_str() + v.size() || errno != 0) {
    return invalid_argument(key + " = '" + v + "': expected a number");
  }
  return d;
}

std::string fmt_bool(bool b) { return b ? "true" : "false"; }

}  // namespace

std::map<std::string, std::string> EnvSettings::to_key_values() const {
  std::string reward;
  for (const auto& v : reward_variants())
    if (v.fingering == task.fingering) reward = v.name;
  return {
      {"scene.hand", scene.hand},
      {"scene.hand_collisions", fmt_bool(scene.hand_collisions)},
      {"task.reward", reward},
      {"task.gravity_compensation", fmt_bool(task.gravity_compensation)},
      {"task.wrong_press_termination", fmt_bool(task.wrong_press_termination)},
      {"task.energy_coef", num(task.energy_coef)},
      {"task.ot_delta", num(task.ot_delta)},
      {"task.ot_margin", num(task.ot_margin)},
      {"task.forearm_weight", num(task.forearm_weight)},
  };
}

Result<EnvSettings> EnvSettings::from_key_values(const std::map<std::string, std::string>& kv) {
  EnvSettings s;
  for (const auto& [key, value] : kv) {
    if (key.rfind("scene.", 0) != 0 && key.rfind("task.", 0) != 0) continue;
    Status st;
    auto set_bool = [&](bool& field) {
      auto b = parse_bool(key, value);
      if (b.ok())
        field = *b;
      else
        st = b.status();
    };
    auto set_double = [&](double& field) {
      auto d = parse_double(key, value);
      if (d.ok())
        field = *d;
      else
        st = d.status();
    };
    if (key == "scene.hand") {
      s.scene.hand = value;
    } else if (key == "scene.hand_collisions") {
      set_bool(s.scene.hand_collisions);
    } else if (key == "task.reward") {
      auto r = parse_reward_variant(value);
      if (r.ok())
        s.task.fingering = *r;
      else
        st = r.status().with_context("task.reward");
    } else if (key == "task.gravity_compensation") {
      set_bool(s.task.gravity_compensation);
    } else if (key == "task.wrong_press_termination") {
      set_bool(s.task.wrong_press_termination);
    } else if (key == "task.energy_coef") {
      set_double(s.task.energy_coef);
    } else if (key == "task.ot_delta") {
      set_double(s.task.ot_delta);
    } else if (key == "task.ot_margin") {
      set_double(s.task.ot_margin);
    } else if (key == "task.forearm_weight") {
      set_double(s.task.forearm_weight);
    } else {
      return invalid_argument("unknown setting '" + key +
                              "' (scene.hand, scene.hand_collisions, task.reward, task.gravity_compensation, "
                              "task.wrong_press_termination, task.energy_coef, task.ot_delta, task.ot_margin, "
                              "task.forearm_weight)");
    }
    if (!st.ok()) return st;
  }
  PIANOLA_RETURN_IF_ERROR(validate(s.task));
  return s;
}

}  // namespace pianola::env
