// Message -> JSON, for `pianola topic echo --json`, status output and logs.
#pragma once

#include <string>

#include "common/messages.h"

namespace pianola {

struct JsonOptions {
  // Arrays longer than this print their first `max_array` items and a count (-1: print everything;
  // output with a limit is for people, not parsers).
  int max_array = -1;
};

// One line of JSON for a plain message of type `type` at `plain`.
std::string to_json(TypeId type, const void* plain, const JsonOptions& options = {});

template <class T>
std::string to_json(const T& message, const JsonOptions& options = {}) {
  return to_json(TypeTraits<T>::kId, &message, options);
}

// `text` as a JSON string literal (with quotes).
std::string json_quote(const std::string& text);

}  // namespace pianola
