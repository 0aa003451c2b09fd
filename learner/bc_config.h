// Behaviour-cloning (DAgger student) hyperparameters: a plain struct with documented defaults
// (STYLE.md point 5), read from "key = value" text (keys "bc.<field>") and stored with every
// checkpoint. The student is the "bc" entry of the learner registry (learner/bc_algorithm.h).
//
// The paper leaves the student, G (gradient steps per DAgger round), the minibatch and the student
// LR open (facts sheet §2); its candidate student is the expert's actor block of Table III: MLP
// [256, 256, 256], GeLU, lr 3e-4. Defaults marked (paper) are that block or Alg. 2; (ours) are
// choices, with the reason.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "common/status.h"

namespace pianola::learner {

struct BcConfig {
  int hidden = 256;  // units per hidden layer (paper, candidate student)
  int layers = 3;    // hidden layers, each Linear + exact GELU (paper, candidate student)
  double lr = 3e-4;  // Adam (paper, candidate student)
  double adam_beta1 = 0.9, adam_beta2 = 0.999, adam_eps = 1e-8;
  double weight_decay = 0.0;  // decoupled (AdamW), as droq.weight_decay
  int batch_size = 256;       // (ours) the expert's
  // (ours) gradient steps per collected step: G = 0.5 x 550 = 275 per 550-step round. A BC update
  // is one actor forward + backward, 0.53 GFLOP at the reference sizes against DroQ's 2.82, so 0.5
  // is about the FLOPs per env step of DroQ's default 0.1 (measured: 9.5 ms per update at batch
  // 256 on one core, 2.6 s of training per round); 275 x 256 = 70k samples a round is some 20
  // passes over D after the warm-up, one pass once D holds ~70k steps.
  double updates_per_step = 0.5;
  int warmup_steps = 2750;  // (paper) 5 expert trajectories x 550 steps before the first update
  // (ours) DAgger trains on ALL data so far: 500k steps is ~900 rounds of 550, above the paper's
  // ~478 trajectories per clip (facts §1), ~0.74 GB of ring when full (learner/replay.h).
  int64_t replay_capacity = 500000;
  // (ours) Clip of the log_std head. Narrower than DroQ's -20: the expert label is one point per
  // state, so maximum likelihood drives std towards 0 once the mean fits; at exp(-20) the NLL's
  // 1/std^2 gradients on the mean are ~1e17 and the sampled student no longer explores. exp(-5) =
  // 0.0067 (pre-tanh) keeps the NLL bounded and the student's samples spread.
  double log_std_min = -5, log_std_max = 2;
  // Expert labels are clamped into [-label_clip, label_clip] before atanh (a label of +-1 has no
  // pre-image under tanh); 0.999 gives |atanh| <= 3.8.
  double label_clip = 0.999;
  int threads = 1;  // intra-op threads for libtorch

  // "bc.hidden = 256" ... one line per field, sorted; doubles in their shortest exact form.
  std::map<std::string, std::string> to_key_values() const;
  // Applies "bc.*" keys of `kv` over the defaults; unknown "bc." keys and bad values are errors
  // naming the key, the value and the expected form; other prefixes are ignored (a checkpoint's
  // whole metadata may be passed). Parsing is the common field table's (common/config.h); sizes are
  // bounded as DroQ's (bc.replay_capacity at most 1e8, bc.batch_size and bc.hidden at most 65536,
  // bc.layers 64, bc.threads 1024). The result is validated.
  static Result<BcConfig> from_key_values(const std::map<std::string, std::string>& kv);
  // Names the first field out of range (and bc.log_std_max not above bc.log_std_min).
  Status validate() const;
};

}  // namespace pianola::learner
