// The tools of floor 0's libraries: DDS topics, songs, checkpoints, plots (cli/main.cpp lists them).
#pragma once

#include "common/cli/command.h"

namespace pianola {

Command topic_command();  // topic_command.cpp: pianola topic list | echo | hz
Command song_command();   // song_command.cpp: pianola song inspect
Command ckpt_command();   // ckpt_command.cpp: pianola ckpt list | pull | serve
Command plot_command();   // plot_command.cpp: pianola plot (CSV columns as a PNG line chart)

}  // namespace pianola
