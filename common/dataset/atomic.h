// Whole-file atomic writes for common/dataset (internal): the file is written under a hidden
// temporary ".NAME.XXXXXX.tmp" in the target's directory, fsynced, renamed onto the target and the
// directory fsynced, so a crash at any moment leaves either no file or a complete one.
#pragma once

#include <functional>
#include <string>

#include "common/status.h"

namespace pianola::dataset {

// Creates the temporary, calls `write(temporary_path)` (which must create and close the file
// there, truncating it), then commits it onto `path`. On any failure the temporary is removed and
// the Status says which step failed; `path` is untouched.
Status write_atomically(const std::string& path, const std::function<Status(const std::string&)>& write);

}  // namespace pianola::dataset
