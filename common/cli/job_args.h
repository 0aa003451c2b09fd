// Flags shared by the commands that start or inspect a specialist job (learner, train, eval), and the
// start and error exit every command shares.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <variant>
#include <vector>

#include "common/cli/args.h"
#include "common/messages.h"

namespace pianola {

// --song FILE | --builtin NAME, --stretch X (default 1.25, RP1M), --clip K.
std::vector<FlagSpec> song_flags();
// --config FILE ("key = value" lines), --set k=v[,k=v...], --reward ot|none, --hand NAME.
std::vector<FlagSpec> config_flags();
// Everything that defines a specialist job: song_flags, config_flags, and --out, --steps, --job,
// --target-f1, --seed, --checkpoint-every, --help (learner and train take these alike), then `extra`.
std::vector<FlagSpec> job_flags(const std::vector<FlagSpec>& extra = {});

Result<Song> song_from_args(const Args& args);

// One component's check of the keys it owns in a job's config, e.g.
//   [](const auto& kv) { return env::EnvSettings::from_key_values(kv).status(); }
// common/ cannot include the components' headers (floor 0), so the commands, which can, pass their
// checks in; each ignores the keys of other prefixes.
using ConfigCheck = std::function<Status(const std::map<std::string, std::string>&)>;

// The effective config: file, then --set, then --reward/--hand, checked as a whole before anything
// starts: every key well formed with a known prefix (config::check_job_config_key), every check in
// `checks` (each component's strict table), every value free of surrounding spaces and control
// characters (so that it can be stored: checkpoints, JobSpec). The first failure is an
// invalid_argument of one line naming the key.
Result<std::map<std::string, std::string>> config_from_args(const Args& args, const std::vector<ConfigCheck>& checks);

// "<song title>-<song id prefix>-c<clip>", a readable and stable job id.
std::string default_job_id(const Song& song, uint32_t clip);

// "learner@host:pid" style ids.
std::string process_id(const std::string& role);

// Every command's error exit: prints "pianola WHO: message" to stderr and returns 2 for a usage error
// (kInvalidArgument), else 1.
int command_failure(const std::string& who, const Status& st);

// Every command's start: parses argv[first..] against `flags` (and the DDS flags when `dds`); on
// --help prints `usage` and the flag list. Returns the Args, or the exit code to return at once
// (0 after --help, 2 for a parse error, already reported).
std::variant<Args, int> parse_command(const std::string& who, int argc, char** argv, int first,
                                      const std::vector<FlagSpec>& flags, const char* usage, bool dds = true);

}  // namespace pianola
