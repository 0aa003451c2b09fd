// Type dispatch for tools that handle any pianola topic by name: runs `fn.template operator()<T>()`
// for the plain message type T with the given TypeId.
#pragma once

#include "common/messages.h"

namespace pianola {

template <class Fn>
auto dispatch_type(TypeId id, Fn&& fn) {
  switch (id) {
#define PIANOLA_DISPATCH_CASE(T) \
  case TypeId::k##T:             \
    return fn.template operator()<T>();
    PIANOLA_MESSAGE_TYPES(PIANOLA_DISPATCH_CASE)
#undef PIANOLA_DISPATCH_CASE
    case TypeId::kCount:
      break;
  }
  return fn.template operator()<Note>();  // unreachable for valid ids
}

}  // namespace pianola
