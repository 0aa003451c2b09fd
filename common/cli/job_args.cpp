#include "common/cli/job_args.h"

#include <cstdio>
#include <unistd.h>

#include "common/checkpoint/archive.h"
#include "common/config.h"
#include "common/music/builtin.h"
#include "common/music/midi.h"
#include "common/process.h"

namespace pianola {

std::vector<FlagSpec> song_flags() {
  return {
      {"song", true, "MIDI file of the song"},
      {"builtin", true,
       "a built-in song instead (middle_c, c_major_scale_right, c_major_scale_two_hands, "
       "chord_progression, twinkle)"},
      {"stretch", true, "temporal stretch before stepping (default 1.25, RP1M)"},
      {"clip", true, "clip index within the song, 550 steps each (default 0)"},
  };
}

std::vector<FlagSpec> config_flags() {
  return {
      {"config", true, "file of 'key = value' lines (droq.*, bc.*, learner.*, task.*, scene.*)"},
      {"set", true, "overrides, e.g. droq.batch_size=128,task.reward=none"},
      {"reward", true, "reward variant: ot (default) or none"},
      {"hand", true, "hand registry entry (default shadow_e3m5)"},
  };
}

std::vector<FlagSpec> job_flags(const std::vector<FlagSpec>& extra) {
  std::vector<FlagSpec> flags = song_flags();
  for (auto& f : config_flags()) flags.push_back(f);
  for (const FlagSpec& f : std::vector<FlagSpec>{
           {"out", true, "checkpoint directory"},
           {"steps", true, "env-step budget (default 100000)"},
           {"updates", true, "update budget: also stop after this many updates (default 0: none)"},
           {"job", true, "job id (default: song title, song id and clip)"},
           {"target-f1", true, "also stop once an evaluation episode reaches this F1"},
           {"seed", true, "run seed (default 1)"},
           {"checkpoint-every", true, "seconds between checkpoints (default 30)"},
           {"help", false, "show this help"},
       })
    flags.push_back(f);
  flags.insert(flags.end(), extra.begin(), extra.end());
  return flags;
}

Result<Song> song_from_args(const Args& args) {
  auto stretch = args.get_double("stretch", 1.25);
  if (!stretch.ok()) return stretch.status();
  if (!(*stretch > 0 && *stretch <= 10)) return invalid_argument("--stretch must be in (0, 10]");
  if (args.has("song") == args.has("builtin"))
    return invalid_argument("give exactly one of --song FILE or --builtin NAME");
  if (args.has("song")) return music::load_song(*args.get("song"), *stretch);
  auto s = music::find_builtin_song(*args.get("builtin"), *stretch);
  if (!s) return invalid_argument("no built-in song '" + *args.get("builtin") + "'");
  return *s;
}

Result<std::map<std::string, std::string>> config_from_args(const Args& args, const std::vector<ConfigCheck>& checks) {
  std::map<std::string, std::string> kv;
  if (auto file = args.get("config")) {
    auto bytes = read_file(*file);
    if (!bytes.ok()) return bytes.status();
    auto parsed = parse_key_values(std::string(bytes->begin(), bytes->end()), *file);
    if (!parsed.ok()) return parsed.status();
    kv = std::move(parsed).value();
  }
  if (auto sets = args.get("set")) {
    size_t pos = 0;
    while (pos <= sets->size()) {
      const size_t comma = sets->find(',', pos);
      const std::string item = sets->substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
      if (!item.empty()) {
        const size_t eq = item.find('=');
        if (eq == std::string::npos || eq == 0) return invalid_argument("--set item '" + item + "' is not key=value");
        kv[item.substr(0, eq)] = item.substr(eq + 1);
      }
      if (comma == std::string::npos) break;
      pos = comma + 1;
    }
  }
  if (auto r = args.get("reward")) kv["task.reward"] = *r;
  if (auto h = args.get("hand")) kv["scene.hand"] = *h;
  // Keys first (a typo in a prefix is the likeliest mistake), then each component's fields, then the
  // text of every value (a component's table says more about its own values than this would).
  for (const auto& [key, value] : kv) PIANOLA_RETURN_IF_ERROR(config::check_job_config_key(key));
  for (const ConfigCheck& check : checks) PIANOLA_RETURN_IF_ERROR(check(kv));
  for (const auto& [key, value] : kv) PIANOLA_RETURN_IF_ERROR(config::check_value_text(key, value));
  return kv;
}

std::string default_job_id(const Song& song, uint32_t clip) {
  std::string title;
  for (char c : song.title) title += (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-') ? c : '_';
  return title + "-" + song.song_id.substr(0, 8) + "-c" + std::to_string(clip);
}

std::string process_id(const std::string& role) { return role + "@" + host_name() + ":" + std::to_string(getpid()); }

int command_failure(const std::string& who, const Status& st) {
  std::fprintf(stderr, "pianola %s: %s\n", who.c_str(), st.message().c_str());
  return st.code() == ErrorCode::kInvalidArgument ? 2 : 1;
}

std::variant<Args, int> parse_command(const std::string& who, int argc, char** argv, int first,
                                      const std::vector<FlagSpec>& flags, const char* usage, bool dds) {
  auto args = Args::parse(argc, argv, first, flags, dds);
  if (!args.ok()) return command_failure(who, args.status());
  if (args->has("help")) {
    std::printf("%s\n%s", usage, flag_help(flags, dds).c_str());
    return 0;
  }
  return std::move(args).value();
}

}  // namespace pianola
