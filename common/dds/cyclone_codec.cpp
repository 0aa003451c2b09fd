#include "common/dds/cyclone_codec.h"

namespace pianola::cyclone {

#define PIANOLA_TO(type, name) to_wire(p.name, w.name, arena);
#define PIANOLA_FROM(type, name) from_wire(w.name, p.name);
#define PIANOLA_CYCLONE_DEFINE(T)                                                                \
  void to_wire(const T& p, pianola_wire_##T& w, Arena& arena) { PIANOLA_FIELDS_##T(PIANOLA_TO) } \
  void from_wire(const pianola_wire_##T& w, T& p) { PIANOLA_FIELDS_##T(PIANOLA_FROM) }
PIANOLA_MESSAGE_TYPES(PIANOLA_CYCLONE_DEFINE)
#undef PIANOLA_CYCLONE_DEFINE
#undef PIANOLA_FROM
#undef PIANOLA_TO

}  // namespace pianola::cyclone
