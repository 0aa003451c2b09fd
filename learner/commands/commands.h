// The learner's command, run by pianola-learner (the one binary that links libtorch).
#pragma once

namespace pianola {

int learner_command_main(int argc, char** argv);  // learner_command.cpp: pianola learner

}  // namespace pianola
