#include "common/dds/fastdds_codec.h"

namespace pianola::fastdds {

#define PIANOLA_TO(type, name) to_wire(p.name, w.name());
#define PIANOLA_FROM(type, name) from_wire(w.name(), p.name);
#define PIANOLA_FASTDDS_DEFINE(T)                                                    \
  void to_wire(const T& p, ::pianola::wire::T& w) { PIANOLA_FIELDS_##T(PIANOLA_TO) } \
  void from_wire(const ::pianola::wire::T& w, T& p) { PIANOLA_FIELDS_##T(PIANOLA_FROM) }
PIANOLA_MESSAGE_TYPES(PIANOLA_FASTDDS_DEFINE)
#undef PIANOLA_FASTDDS_DEFINE
#undef PIANOLA_FROM
#undef PIANOLA_TO

}  // namespace pianola::fastdds
