// The piano-playing task of RP1M (facts sheet §3-§8): two hands play one clip's note trajectory.
//
// One PianoEnv per simulating thread (it owns its mjData); the compiled Scene is shared read-only.
// Not thread-safe. Deterministic: the same scene, trajectory and actions give bit-identical
// observations and rewards (the task itself draws no random numbers; exploration noise is the
// caller's, seeded from run, job and actor).
//
// Step order (dm_control's, facts sheet §3): action -> ctrl (rescaled from [-1, 1] to each
// actuator's ctrlrange) and sustain; 10 x {mj_step2, mj_step1} so positions and contacts are those of
// the new state; t += 1; key state and activation from the joint angles; reward terms against the
// goal row of the step just executed; observation refresh (the goal is not refreshed on the last
// step, as in the reference); episode ends when t == number of steps (a time limit, not a failure).
//
// Observation (1144 for Shadow hands), in this order:
//   [0, 979)      goal window: 11 rows of [88 keys, sustain], rows t..t+10 (zeros past the end)
//   [979, 1067)   key state, joint angle clipped to [0, max] and divided by max
//   [1067]        sustain state, the sustain command in [0, 1]
//   [1068, 1098)  fingertip world positions, right hand th ff mf rf lf then left hand
//   [1098, 1144)  hand joint positions, right hand's 23 (facts sheet §4.1 order) then left
// Hands are right-then-left in both the action and the observation (the reference code's flattening
// puts the left hand first in the observation; pianola documents one order instead).
#pragma once

#include <bitset>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "actors/env/assignment.h"
#include "actors/env/gravcomp.h"
#include "actors/env/metrics.h"
#include "actors/env/physics.h"
#include "actors/env/scene.h"
#include "common/messages.h"
#include "common/music/trajectory.h"
#include "common/status.h"

namespace pianola::env {

enum class FingeringReward {
  kOptimalTransport,  // RP1M: fingertips x active keys solved exactly each step (default)
  kNone,              // the paper's no-fingering baseline
};

// Reward variants, one line each in `pianola env info`. Explicit list (STYLE.md point 3).
struct RewardVariant {
  std::string name;  // "ot" | "none"
  FingeringReward fingering;
  std::string summary;
};
std::vector<RewardVariant> reward_variants();
Result<FingeringReward> parse_reward_variant(const std::string& name);

struct TaskConfig {
  FingeringReward fingering = FingeringReward::kOptimalTransport;
  int substeps = 10;                     // physics steps per control step (0.05 s / 0.005 s)
  bool gravity_compensation = true;      // weight of every hand body cancelled (actors/env/gravcomp.h)
  bool wrong_press_termination = false;  // end (terminal) on any key pressed that should not be
  double energy_coef = 5e-3;             // energy penalty per |actuator force| x |actuator velocity|
  double ot_delta = 0.01;                // m: an OT pair within this distance scores 1
  double ot_margin = 0.1;                // m: gaussian margin (value 0.1 at delta + margin)
  double forearm_weight = 0.5;           // reward for the two forearms not touching
};

// Names the first field out of range.
Status validate(const TaskConfig& config);

struct StepResult {
  float reward = 0;
  RewardTerms terms;       // the five terms, already weighted; reward is their sum
  bool terminal = false;   // failure termination (discount 0); only with wrong_press_termination
  bool truncated = false;  // reached the end of the clip (time limit: bootstrap continues)
  bool done() const { return terminal || truncated; }
};

// The scene has two hands (right, left) of one registry embodiment, each observed at five fingertips.
inline constexpr int kHands = 2;
inline constexpr int kFingertipsPerHand = 5;

// The dimensions of an environment, for `pianola env info` and to check samples.
struct EnvDims {
  int observation = 0, action = 0, state = 0;  // state = observation minus the goal window
  int goal = kGoalDim, keys = kPianoKeys, fingertips = kHands * kFingertipsPerHand * 3, hand_joints = 0;
  int nq = 0, nv = 0, nu = 0, nbody = 0, ngeom = 0;
};

// The sizes of what a transition of a scene of `config` carries (non-goal state, action), from the
// hand registry alone: no model is compiled, so a learner can size its networks and announce them in
// its JobSpec before any actor exists. Equal to PianoEnv::dims()'s state and action (tested for every
// registry entry). kInvalidArgument naming scene.hand for an unknown hand.
struct TransitionDims {
  int state = 0;
  int action = 0;
};
Result<TransitionDims> transition_dims(const SceneConfig& config);

class PianoEnv {
 public:
  PianoEnv(std::shared_ptr<const Scene> scene, const TaskConfig& config);

  EnvDims dims() const;
  int observation_dim() const { return obs_dim_; }
  int action_dim() const { return scene_->action_dim; }

  // Starts an episode on `trajectory` (one clip). Physics reset to qpos = qvel = 0, t = 0.
  void reset(std::shared_ptr<const music::NoteTrajectory> trajectory);

  // One control step; `action` has action_dim() values, clipped to [-1, 1]. Must not be called
  // once done() (checked).
  StepResult step(std::span<const float> action);

  std::span<const float> observation() const { return obs_; }
  int t() const { return t_; }
  int num_steps() const { return trajectory_ ? trajectory_->num_steps() : 0; }
  bool done() const { return done_; }

  const std::bitset<kPianoKeys>& pressed() const { return activation_; }
  bool sustain_pressed() const { return sustain_state_ >= 0.5; }
  EpisodeMetrics metrics() const { return metrics_.result(); }
  RewardTerms episode_terms() const { return episode_terms_; }

  // Wall time spent in physics (the mj_step2/mj_step1 substeps) and in everything else step()
  // does (rewards, OT, metrics, observation), since construction. For `pianola bench env`.
  struct Profile {
    double physics_s = 0, task_s = 0;
    uint64_t steps = 0;
  };
  const Profile& profile() const { return profile_; }
  // How the substeps run (actors/env/physics.h): its broadphase() is null when the scene uses
  // MuJoCo's own, its actuation() empty when MuJoCo's dense actuation runs.
  const Physics& physics() const { return *physics_; }
  const ContactBroadphase* broadphase() const { return physics_->broadphase(); }

  const Scene& scene() const { return *scene_; }
  const mjData* data() const { return data_.get(); }
  // For scripted tests that drive the physics directly (e.g. put a fingertip on a key).
  mjData* mutable_data() { return data_.get(); }

 private:
  void update_keys();
  void write_observation();
  double ot_fingering(const music::GoalStep& goal);
  bool forearms_collide() const;

  std::shared_ptr<const Scene> scene_;
  TaskConfig config_;
  std::unique_ptr<Physics> physics_;
  DataPtr data_;
  std::shared_ptr<const music::NoteTrajectory> trajectory_;
  int obs_dim_ = 0;
  int t_ = 0;
  bool done_ = true;
  double sustain_state_ = 0;
  std::bitset<kPianoKeys> activation_;
  std::array<double, kPianoKeys> key_state_{};  // normalized [0, 1]
  std::vector<float> obs_;
  std::unique_ptr<GravityCompensation> gravcomp_;  // null without gravity compensation
  MetricsAccumulator metrics_;
  RewardTerms episode_terms_;
  AssignmentSolver solver_;
  std::vector<double> cost_;
  Profile profile_;
};

}  // namespace pianola::env
