// `pianola env info`: the piano environment's dimensions, layouts and model sizes.
#include <cstdio>
#include <string>

#include "actors/commands/commands.h"
#include "actors/env/task.h"
#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/json.h"

namespace pianola {
namespace {

constexpr const char* kUsage =
    "usage: pianola env info [--hand NAME] [--json] [--xml]\n"
    "\n"
    "Builds the piano scene (88-key piano and two hands from the hand registry, generated from\n"
    "primitives) and prints its dimensions: observation and action layouts, nq, nv, nu, bodies, geoms,\n"
    "the registered hands and reward variants. --xml prints the generated MJCF instead.\n";

const std::vector<FlagSpec> kFlags = {
    {"hand", true, "hand registry entry (default shadow_e3m5)"},
    {"json", false, "print one JSON object"},
    {"xml", false, "print the generated MJCF document"},
    {"help", false, "show this help"},
};

int fail(const Status& st) { return command_failure("env", st); }

struct Segment {
  const char* name;
  int begin, size;
};

int run_env(int argc, char** argv) {
  if (argc < 3 || std::string(argv[2]) != "info") {
    std::fprintf(stderr, "%s", kUsage);
    return 2;
  }
  auto args = Args::parse(argc, argv, 3, kFlags, false);
  if (!args.ok()) return fail(args.status());
  if (args->has("help")) {
    std::printf("%s\n%s", kUsage, flag_help(kFlags, false).c_str());
    return 0;
  }
  env::SceneConfig sc;
  sc.hand = args->get_or("hand", sc.hand);
  auto scene = env::build_scene(sc);
  if (!scene.ok()) return fail(scene.status());
  if (args->has("xml")) {
    std::fputs((*scene)->xml.c_str(), stdout);
    return 0;
  }
  const env::PianoEnv penv(*scene, env::TaskConfig{});
  const env::EnvDims d = penv.dims();
  const int joints = d.hand_joints;
  const Segment obs[] = {
      {"goal (11 x [88 keys, sustain])", 0, kGoalDim},
      {"key state (normalized)", kGoalDim, 88},
      {"sustain state", kGoalDim + 88, 1},
      {"fingertips xyz (right th..lf, left th..lf)", kGoalDim + 89, 30},
      {"hand joints (right, left)", kGoalDim + 119, joints},
  };
  const int per_hand = static_cast<int>((*scene)->hands[0].actuators.size());
  const Segment act[] = {
      {"right hand actuators", 0, per_hand},
      {"left hand actuators", per_hand, per_hand},
      {"sustain", 2 * per_hand, 1},
  };
  const auto& sp = *scene;
  const std::string broadphase = sp->pair_pool ? "pianola (" + std::to_string(sp->pair_pool->npair) + "-pair pool)"
                                               : "mujoco: " + sp->broadphase_note;
  const std::string actuation = penv.physics().actuation_summary();
  if (args->has("json")) {
    std::string j = "{\"hand\":" + json_quote(sc.hand) + ",\"observation\":" + std::to_string(d.observation) +
                    ",\"action\":" + std::to_string(d.action) + ",\"state\":" + std::to_string(d.state) +
                    ",\"goal\":" + std::to_string(d.goal) + ",\"nq\":" + std::to_string(d.nq) +
                    ",\"nv\":" + std::to_string(d.nv) + ",\"nu\":" + std::to_string(d.nu) +
                    ",\"nbody\":" + std::to_string(d.nbody) + ",\"ngeom\":" + std::to_string(d.ngeom) +
                    ",\"physics_dt\":" + std::to_string(sc.physics_dt) + ",\"substeps\":10" +
                    ",\"broadphase\":" + json_quote(broadphase) + ",\"actuation\":" + json_quote(actuation);
    auto segs = [&j](const char* key, const Segment* s, int n) {
      j += std::string(",\"") + key + "\":[";
      for (int i = 0; i < n; ++i) {
        j += (i ? "," : "") + std::string("{\"name\":") + json_quote(s[i].name) +
             ",\"begin\":" + std::to_string(s[i].begin) + ",\"size\":" + std::to_string(s[i].size) + "}";
      }
      j += "]";
    };
    segs("observation_layout", obs, 5);
    segs("action_layout", act, 3);
    j += ",\"hands\":[";
    bool first = true;
    for (const auto& h : env::hand_registry()) {
      j += (first ? "" : ",") + std::string("{\"name\":") + json_quote(h.name) +
           ",\"summary\":" + json_quote(h.summary) + "}";
      first = false;
    }
    j += "],\"reward_variants\":[";
    first = true;
    for (const auto& v : env::reward_variants()) {
      j += (first ? "" : ",") + std::string("{\"name\":") + json_quote(v.name) +
           ",\"summary\":" + json_quote(v.summary) + "}";
      first = false;
    }
    j += "]}";
    std::printf("%s\n", j.c_str());
    return 0;
  }
  std::printf("hand %s: observation %d, action %d, transition state %d (observation minus the goal)\n", sc.hand.c_str(),
              d.observation, d.action, d.state);
  std::printf("model: nq %d, nv %d, nu %d (sustain is not a MuJoCo actuator), %d bodies, %d geoms\n", d.nq, d.nv, d.nu,
              d.nbody, d.ngeom);
  std::printf("timing: physics %.4f s x 10 substeps = control %.3f s\n", sc.physics_dt, sc.physics_dt * 10);
  std::printf("contact broadphase: %s\n", broadphase.c_str());
  std::printf("actuation: %s\n\nobservation layout:\n", actuation.c_str());
  for (const auto& s : obs) std::printf("  [%4d, %4d)  %s\n", s.begin, s.begin + s.size, s.name);
  std::printf("action layout (each in [-1, 1], rescaled to the actuator's ctrlrange):\n");
  for (const auto& s : act) std::printf("  [%4d, %4d)  %s\n", s.begin, s.begin + s.size, s.name);
  std::printf("hands:\n");
  for (const auto& h : env::hand_registry()) std::printf("  %-14s %s\n", h.name.c_str(), h.summary.c_str());
  std::printf("reward variants (--reward):\n");
  for (const auto& v : env::reward_variants()) std::printf("  %-14s %s\n", v.name.c_str(), v.summary.c_str());
  return 0;
}

}  // namespace

Command env_command() { return {"env", "piano environment facts (env info)", &run_env}; }

}  // namespace pianola
