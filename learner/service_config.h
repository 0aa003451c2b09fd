// The learner service's own keys ("learner.*"), the same for every learning algorithm: a typed
// table (common/config.h) so that a typo is an error naming the key, checked by `train` and `up`
// before anything starts (this library has no libtorch).
#pragma once

#include <map>
#include <string>

#include "common/status.h"

namespace pianola::learner {

// How the update-to-data ratio is held.
enum class Collection {
  // Both sides: the learner samples at most the ratio allows (SamplesPerInsertLimiter) and its
  // actors hold back when their inserts run ahead of it (InsertCredit). The achieved ratio follows
  // the configured one (droq.updates_per_step).
  kHeld,
  // Only the sampling side: actors never wait, so with fast actors the learner trains on far fewer
  // updates per env step than configured (about 0.03-0.06 on a CPU learner).
  kUnthrottled,
};

struct ServiceConfig {
  std::string algorithm = "droq";             // learner.algorithm: a name of learner/registry.h
  Collection collection = Collection::kHeld;  // learner.collection: held | unthrottled

  // Applies the "learner.*" keys of `kv` over the defaults (other prefixes are ignored); unknown
  // learner.* keys and bad values are errors naming the key and what is expected.
  static Result<ServiceConfig> from_key_values(const std::map<std::string, std::string>& kv);
  std::map<std::string, std::string> to_key_values() const;
};

const char* collection_name(Collection c);

}  // namespace pianola::learner
