#include "learner/service_config.h"

#include <utility>
#include <vector>

#include "common/config.h"

namespace pianola::learner {
namespace {

const std::vector<std::pair<std::string, Collection>>& collection_names() {
  static const std::vector<std::pair<std::string, Collection>> kNames = {{"held", Collection::kHeld},
                                                                         {"unthrottled", Collection::kUnthrottled}};
  return kNames;
}

const config::Table<ServiceConfig>& table() {
  using C = ServiceConfig;
  static const config::Table<C> kTable(
      {"learner."}, {config::string_field<C>("learner.algorithm", &C::algorithm),
                     config::enum_field<C, Collection>("learner.collection", &C::collection, collection_names())});
  return kTable;
}

}  // namespace

Result<ServiceConfig> ServiceConfig::from_key_values(const std::map<std::string, std::string>& kv) {
  ServiceConfig c;
  PIANOLA_RETURN_IF_ERROR(table().apply(kv, c));
  PIANOLA_RETURN_IF_ERROR(table().check(c));
  return c;
}

std::map<std::string, std::string> ServiceConfig::to_key_values() const { return table().to_key_values(*this); }

const char* collection_name(Collection c) {
  for (const auto& [name, value] : collection_names())
    if (value == c) return name.c_str();
  return "unknown";
}

}  // namespace pianola::learner
