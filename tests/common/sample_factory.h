// Seeded random, valid instances of every message type, for round-trip tests.
#pragma once

#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "common/messages.h"

namespace pianola::testing {

class SampleFactory {
 public:
  explicit SampleFactory(uint64_t seed) : rng_(seed) {}

  template <class T>
  T make() {
    T v{};
    fill(v);
    return v;
  }

 private:
  template <class V>
  requires std::is_arithmetic_v<V>
  void fill(V& v) {
    if constexpr (std::is_same_v<V, bool>) {
      v = (rng_() & 1) != 0;
    } else if constexpr (std::is_floating_point_v<V>) {
      v = static_cast<V>(std::uniform_real_distribution<double>(0.0, 1.0)(rng_));
    } else {
      v = static_cast<V>(rng_());
    }
  }
  template <class E>
  requires std::is_enum_v<E>
  void fill(E& e) {
    e = static_cast<E>(rng_() % 2);  // every enum has at least two values
  }
  void fill(std::string& s) {
    const size_t n = 1 + rng_() % 16;
    s.clear();
    for (size_t i = 0; i < n; ++i) s += static_cast<char>('a' + rng_() % 26);
  }
  template <class V>
  void fill(std::vector<V>& v) {
    v.resize(rng_() % 5);
    for (auto& x : v) fill(x);
  }

#define PIANOLA_FILL_FIELD(type, name) fill(v.name);
#define PIANOLA_FILL_STRUCT(T) \
  void fill(T& v) { PIANOLA_FIELDS_##T(PIANOLA_FILL_FIELD) make_valid(v); }
  PIANOLA_MESSAGE_TYPES(PIANOLA_FILL_STRUCT)
#undef PIANOLA_FILL_STRUCT
#undef PIANOLA_FILL_FIELD

  // Fix-ups so the sample passes validate(): the bus drops invalid samples.
  template <class T>
  void make_valid(T&) {}
  void make_valid(Note& n) {
    n.pitch = static_cast<uint8_t>(21 + rng_() % 88);
    n.offset_s = n.onset_s + 0.25;
  }
  void make_valid(Song& s) { s.stretch = 1.25; }
  void make_valid(Clip& c) { c.num_steps = 1 + c.num_steps % 550; }
  void make_valid(Transition& t) {
    t.state.resize(kStateDim, 0.5f);
    t.next_state.resize(kStateDim, 0.25f);
    t.action.resize(kActionDim, -0.5f);
  }
  void make_valid(JobSpec& j) {
    j.state_dim = 1 + j.state_dim % kMaxStateDim;
    j.action_dim = 1 + j.action_dim % kMaxActionDim;
  }
  void make_valid(TransitionBatch& b) {
    if (b.transitions.empty()) fill(b.transitions.emplace_back());
    for (auto& t : b.transitions) {
      t.job_id = b.job_id;
      t.actor_id = b.actor_id;
    }
  }
  void make_valid(Tensor& t) {
    uint64_t n = 1;
    for (auto& d : t.shape) n *= (d = 1 + d % 4);
    t.values.resize(n, 0.125f);
  }
  void make_valid(PolicyWeights& w) { w.version = 1 + w.version % 1000; }
  void make_valid(ExpertVerdict& v) {
    if (!v.accepted && v.reason.empty()) v.reason = "below the floor";
  }
  // Whole rows: a 1..4-step chunk of 3-float states and 2-float actions (values in [0, 1] fit every
  // range: actions [-1, 1], F1 [0, 1]); the last chunk's totals add up.
  void make_valid(LabelledSteps& c) {
    c.num_steps = 1 + c.num_steps % 4;
    c.first_step %= 1000;
    const size_t n = c.num_steps;
    c.states.resize((n + 1) * 3, 0.5f);
    c.expert_actions.resize(n * 2, 0.25f);
    c.actions.resize(n * 2, -0.75f);
    c.rewards.resize(n, 1.5f);
    c.step_f1.resize(n, 0.5f);
    c.total_steps = c.first_step + c.num_steps;
    c.episode_return = static_cast<double>(c.total_steps) * 1.5;
  }
  void make_valid(CheckpointManifest& m) {
    m.chunk_bytes = 1 << 20;
    m.num_chunks = static_cast<uint32_t>(m.chunk_sha256.size());
    m.total_bytes = m.num_chunks == 0 ? 0 : (uint64_t{m.num_chunks} - 1) * m.chunk_bytes + 17;
  }

  std::mt19937_64 rng_;
};

}  // namespace pianola::testing
