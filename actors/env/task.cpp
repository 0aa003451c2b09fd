#include "actors/env/task.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <tuple>

namespace pianola::env {
namespace {

// dm_control's tolerance with a gaussian sigmoid and value 0.1 at the margin (facts sheet §6.1).
inline double tolerance(double x, double lo, double hi, double margin) {
  if (x >= lo && x <= hi) return 1.0;
  const double d = (x < lo ? lo - x : x - hi) / margin;
  constexpr double kScale = 2.1459660262893472;  // sqrt(-2 ln 0.1)
  const double z = d * kScale;
  return std::exp(-0.5 * z * z);
}

}  // namespace

std::vector<RewardVariant> reward_variants() {
  return {
      {"ot", FingeringReward::kOptimalTransport,
       "key press + sustain + energy + forearm collision + optimal-transport fingering (RP1M, default)"},
      {"none", FingeringReward::kNone, "the same without a fingering term (the paper's baseline)"},
  };
}

Result<FingeringReward> parse_reward_variant(const std::string& name) {
  std::string names;
  for (const auto& v : reward_variants()) {
    if (v.name == name) return v.fingering;
    names += (names.empty() ? "" : ", ") + v.name;
  }
  return invalid_argument("unknown reward variant '" + name + "' (known: " + names + ")");
}

Status validate(const TaskConfig& c) {
  if (c.substeps < 1 || c.substeps > 100) return invalid_argument("task.substeps must be in 1..100");
  if (!(c.energy_coef >= 0)) return invalid_argument("task.energy_coef must be >= 0");
  if (!(c.ot_delta >= 0)) return invalid_argument("task.ot_delta must be >= 0");
  if (!(c.ot_margin > 0)) return invalid_argument("task.ot_margin must be > 0");
  if (!(c.forearm_weight >= 0)) return invalid_argument("task.forearm_weight must be >= 0");
  return Status::success();
}

PianoEnv::PianoEnv(std::shared_ptr<const Scene> scene, const TaskConfig& config)
    : scene_(std::move(scene)), config_(config) {
  PIANOLA_CHECK(scene_ != nullptr);
  PIANOLA_CHECK(validate(config_).ok(), "TaskConfig must be validated before constructing PianoEnv");
  const mjModel* m = scene_->m();
  physics_ = std::make_unique<Physics>(m, scene_->pair_pool.get(), scene_->sparse_actuation);
  data_.reset(mj_makeData(m));
  PIANOLA_CHECK(data_ != nullptr);
  static_assert(std::tuple_size_v<decltype(scene_->hands)> == kHands);
  static_assert(std::tuple_size_v<decltype(scene_->hands[0].fingertip_sites)> == kFingertipsPerHand);
  obs_dim_ = kGoalDim + kPianoKeys + 1 + kHands * kFingertipsPerHand * 3 +
             static_cast<int>(scene_->hands[0].joint_qpos.size() + scene_->hands[1].joint_qpos.size());
  obs_.assign(static_cast<size_t>(obs_dim_), 0.0f);
  if (config_.gravity_compensation) {
    std::vector<int> bodies;
    for (const auto& hand : scene_->hands) bodies.insert(bodies.end(), hand.bodies.begin(), hand.bodies.end());
    gravcomp_ = std::make_unique<GravityCompensation>(m, bodies);
  }
  cost_.reserve(10 * kPianoKeys);
}

Result<TransitionDims> transition_dims(const SceneConfig& config) {
  const auto hand = find_hand(config.hand);
  if (!hand)
    return invalid_argument("scene.hand = '" + config.hand +
                            "' is not in the hand registry (pianola env info lists it)");
  TransitionDims d;
  d.state = kPianoKeys + 1 + kHands * (kFingertipsPerHand * 3 + hand->observed_joints);
  d.action = kHands * hand->action_dim + 1;  // + sustain
  return d;
}

EnvDims PianoEnv::dims() const {
  const mjModel* m = scene_->m();
  EnvDims d;
  d.observation = obs_dim_;
  d.action = action_dim();
  d.state = obs_dim_ - kGoalDim;
  d.hand_joints = static_cast<int>(scene_->hands[0].joint_qpos.size() + scene_->hands[1].joint_qpos.size());
  d.nq = m->nq, d.nv = m->nv, d.nu = m->nu, d.nbody = m->nbody, d.ngeom = m->ngeom;
  return d;
}

void PianoEnv::reset(std::shared_ptr<const music::NoteTrajectory> trajectory) {
  PIANOLA_CHECK(trajectory != nullptr && trajectory->num_steps() > 0);
  trajectory_ = std::move(trajectory);
  const mjModel* m = scene_->m();
  mjData* d = data_.get();
  mj_resetData(m, d);
  physics_->forward(d);
  // Each hand body's weight held up (MuJoCo 2.2.2 has no gravcomp): joint forces for the next step.
  if (gravcomp_) gravcomp_->apply(m, d);
  t_ = 0;
  done_ = false;
  sustain_state_ = 0;
  metrics_.reset();
  episode_terms_ = RewardTerms{};
  update_keys();
  write_observation();
}

void PianoEnv::update_keys() {
  const mjData* d = data_.get();
  for (int k = 0; k < kPianoKeys; ++k) {
    const double max = scene_->key_max_angle[k];
    const double q = std::clamp(d->qpos[scene_->key_qpos[k]], 0.0, max);
    key_state_[k] = q / max;
    activation_[k] = std::abs(q - max) <= kKeyActivationTolerance;
  }
}

void PianoEnv::write_observation() {
  const mjData* d = data_.get();
  float* o = obs_.data();
  music::goal_window(*trajectory_, music::observation_goal_step(t_, trajectory_->num_steps()),
                     std::span<float>(o, kGoalDim));
  o += kGoalDim;
  for (int k = 0; k < kPianoKeys; ++k) *o++ = static_cast<float>(key_state_[k]);
  *o++ = static_cast<float>(sustain_state_);
  for (const auto& hand : scene_->hands)
    for (int s : hand.fingertip_sites)
      for (int i = 0; i < 3; ++i) *o++ = static_cast<float>(d->site_xpos[3 * s + i]);
  for (const auto& hand : scene_->hands)
    for (int a : hand.joint_qpos) *o++ = static_cast<float>(d->qpos[a]);
  PIANOLA_CHECK(o == obs_.data() + obs_.size());
}

double PianoEnv::ot_fingering(const music::GoalStep& goal) {
  const int nkeys = static_cast<int>(goal.keys.count());
  if (nkeys == 0) return 1.0;
  const mjModel* m = scene_->m();
  const mjData* d = data_.get();
  // Candidates: the 10 fingertips, left hand first (the reference's order; no hand split).
  constexpr int kFingers = 10;
  cost_.resize(static_cast<size_t>(kFingers * nkeys));
  double targets[3 * kPianoKeys];
  int n = 0;
  for (int k = 0; k < kPianoKeys; ++k) {
    if (!goal.keys[k]) continue;
    // Target: 35 % of the half-length towards the player and half the half-height up from the key
    // geom's centre, in world x and z; it moves with the key.
    const int g = scene_->key_geoms[k];
    targets[3 * n + 0] = d->geom_xpos[3 * g + 0] + 0.35 * m->geom_size[3 * g + 0];
    targets[3 * n + 1] = d->geom_xpos[3 * g + 1];
    targets[3 * n + 2] = d->geom_xpos[3 * g + 2] + 0.5 * m->geom_size[3 * g + 2];
    ++n;
  }
  int row = 0;
  for (int h : {1, 0}) {
    for (int s : scene_->hands[static_cast<size_t>(h)].fingertip_sites) {
      const double* p = d->site_xpos + 3 * s;
      for (int j = 0; j < nkeys; ++j) {
        const double dx = p[0] - targets[3 * j], dy = p[1] - targets[3 * j + 1], dz = p[2] - targets[3 * j + 2];
        cost_[static_cast<size_t>(row * nkeys + j)] = std::sqrt(dx * dx + dy * dy + dz * dz);
      }
      ++row;
    }
  }
  const auto assignment = solver_.solve(cost_, kFingers, nkeys);
  double sum = 0;
  int pairs = 0;
  for (int r = 0; r < kFingers; ++r) {
    if (assignment[static_cast<size_t>(r)] < 0) continue;
    sum += tolerance(cost_[static_cast<size_t>(r * nkeys + assignment[static_cast<size_t>(r)])], 0.0, config_.ot_delta,
                     config_.ot_margin);
    ++pairs;
  }
  return pairs == 0 ? 1.0 : sum / pairs;
}

bool PianoEnv::forearms_collide() const {
  const mjModel* m = scene_->m();
  const mjData* d = data_.get();
  const int rf = scene_->hands[0].forearm_body, lf = scene_->hands[1].forearm_body;
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    if (c.dist > 1e-8) continue;
    const int b1 = m->geom_bodyid[c.geom1], b2 = m->geom_bodyid[c.geom2];
    if ((b1 == rf && b2 == lf) || (b1 == lf && b2 == rf)) return true;
  }
  return false;
}

StepResult PianoEnv::step(std::span<const float> action) {
  PIANOLA_CHECK(!done_, "step() called on a finished episode: call reset()");
  PIANOLA_CHECK(static_cast<int>(action.size()) == action_dim());
  const mjModel* m = scene_->m();
  mjData* d = data_.get();
  const auto start = std::chrono::steady_clock::now();

  size_t a = 0;
  for (const auto& hand : scene_->hands) {
    for (int id : hand.actuators) {
      const double x = std::clamp(static_cast<double>(action[a++]), -1.0, 1.0);
      const double lo = m->actuator_ctrlrange[2 * id], hi = m->actuator_ctrlrange[2 * id + 1];
      d->ctrl[id] = lo + (x + 1.0) * 0.5 * (hi - lo);
    }
  }
  sustain_state_ = (std::clamp(static_cast<double>(action[a]), -1.0, 1.0) + 1.0) * 0.5;

  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < config_.substeps; ++i) {
    physics_->step(d);
    if (gravcomp_) gravcomp_->apply(m, d);
  }
  const auto t1 = std::chrono::steady_clock::now();
  // Key state is refreshed after every substep in the reference, but only the last one is read by
  // the observation, reward and metrics (pianola makes no audio), so it is computed once.
  update_keys();

  const music::GoalStep& goal = trajectory_->step(t_);
  ++t_;

  StepResult r;
  // Key press: closeness of the goal keys to fully down, plus half for no wrong key down.
  double press = 0;
  const int ngoal = static_cast<int>(goal.keys.count());
  if (ngoal > 0) {
    double sum = 0;
    for (int k = 0; k < kPianoKeys; ++k)
      if (goal.keys[k]) sum += tolerance(1.0 - key_state_[k], 0.0, 0.05, 0.5);
    press = 0.5 * sum / ngoal;
  }
  const bool wrong_press = (activation_ & ~goal.keys).any();
  press += 0.5 * (wrong_press ? 0.0 : 1.0);
  r.terms.key_press = static_cast<float>(press);

  const double sustain_err = (goal.sustain ? 1.0 : 0.0) - (sustain_state_ >= 0.5 ? 1.0 : 0.0);
  r.terms.sustain = static_cast<float>(tolerance(sustain_err, 0.0, 0.05, 0.5));

  double energy = 0;
  for (const auto& hand : scene_->hands)
    for (int id : hand.actuators) energy += std::abs(d->actuator_force[id]) * std::abs(d->actuator_velocity[id]);
  r.terms.energy = static_cast<float>(-config_.energy_coef * energy);

  r.terms.fingering =
      config_.fingering == FingeringReward::kOptimalTransport ? static_cast<float>(ot_fingering(goal)) : 0.0f;
  r.terms.collision = static_cast<float>(forearms_collide() ? 0.0 : config_.forearm_weight);

  r.reward = r.terms.key_press + r.terms.sustain + r.terms.energy + r.terms.fingering + r.terms.collision;
  episode_terms_.key_press += r.terms.key_press;
  episode_terms_.sustain += r.terms.sustain;
  episode_terms_.energy += r.terms.energy;
  episode_terms_.fingering += r.terms.fingering;
  episode_terms_.collision += r.terms.collision;

  metrics_.add(goal.keys, activation_, goal.sustain, sustain_state_ >= 0.5);

  r.truncated = t_ == trajectory_->num_steps();
  r.terminal = config_.wrong_press_termination && wrong_press;
  done_ = r.done();
  write_observation();
  const auto t2 = std::chrono::steady_clock::now();
  profile_.physics_s += std::chrono::duration<double>(t1 - t0).count();
  profile_.task_s += std::chrono::duration<double>((t2 - t1) + (t0 - start)).count();
  ++profile_.steps;
  return r;
}

}  // namespace pianola::env
