// DroQ hyperparameters: a plain struct with documented defaults (STYLE.md point 5), read from
// "key = value" text (keys "droq.<field>") and stored with every checkpoint.
//
// Where the OmniPianist paper's table and the robopianist-rl code differ (facts sheet §10), the
// default is marked (paper) or (code); both values are in the comment.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "common/status.h"

namespace pianola::learner {

struct DroqConfig {
  int hidden = 256;        // units per hidden layer (both)
  int layers = 3;          // hidden layers (both)
  double dropout = 0.01;   // critic dropout (both)
  bool layer_norm = true;  // critic LayerNorm after dropout (both)
  int num_critics = 2;     // Q ensemble size (both)
  double lr = 3e-4;        // Adam, actor, critics and temperature (both)
  double adam_beta1 = 0.9, adam_beta2 = 0.999, adam_eps = 1e-8;
  double weight_decay = 0.0;                  // (code) 0; paper 1e-6. Decoupled (AdamW), actor + critics
  int batch_size = 256;                       // (both)
  double discount = 0.88;                     // (paper, RP1M table) 0.88; code run.sh 0.8, code default 0.99
  double tau = 0.005;                         // (code) Polyak rate; the paper's "EMA momentum 0.05" is ambiguous
  double init_temperature = 1.0;              // (code)
  double target_entropy_per_action = -0.5;    // target entropy = this x action dim (code: -19.5 for 39)
  double log_std_min = -20, log_std_max = 2;  // (code)
  int warmup_steps = 5000;                    // env steps of uniform random actions before learning (both)
  int64_t replay_capacity = 1000000;          // transitions (both)
  double updates_per_step = 0.1;              // measured (README, learning): 0.1 learnt most per core-hour; code UTD 1
  int threads = 1;                            // intra-op threads for libtorch
  bool cuda = false;                          // use CUDA when the linked libtorch has it

  // "droq.hidden = 256" ... one line per field, sorted; doubles in their shortest exact form.
  std::map<std::string, std::string> to_key_values() const;
  // Applies "droq.*" keys of `kv` over the defaults; unknown "droq." keys and bad values are
  // errors naming the key, the value and the expected form. Other prefixes are ignored (so a
  // checkpoint's whole metadata may be passed). Parsing is the common field table's
  // (common/config.h): whole numbers for ints, plain finite decimals for doubles (no spaces, hex,
  // inf or nan); bools are true or false; every size has an upper bound (droq.replay_capacity at
  // most 1e8, droq.batch_size and droq.hidden at most 65536, droq.threads 1024, ...). The result
  // is validated.
  static Result<DroqConfig> from_key_values(const std::map<std::string, std::string>& kv);
  // Names the first field out of range.
  Status validate() const;
};

}  // namespace pianola::learner
