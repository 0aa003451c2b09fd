// `pianola dataset record DIR`: the recorder process (common/dataset/recorder.h), added to
// `pianola dataset`'s verbs at the front door (cli/main.cpp), so that pianola_dataset_tools needs
// no DDS.
#pragma once

#include "common/dataset/commands.h"

namespace pianola {

DatasetSubcommand dataset_record_subcommand();

}  // namespace pianola
