// placeholder: being written
#include "cli/commands.h"
namespace pianola {
Command env_command() { return {"env", "piano environment facts (being written)", [](int, char**) { return 1; }}; }
}  // namespace pianola
