// placeholder: being written
#include "cli/commands.h"
namespace pianola {
Command song_command() { return {"song", "inspect a MIDI file (being written)", [](int, char**) { return 1; }}; }
}  // namespace pianola
