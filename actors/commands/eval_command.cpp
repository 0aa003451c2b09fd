// `pianola eval`: F1, precision, recall and sustain F1 of a checkpoint's policy on a song, with the
// Eigen policy (no libtorch) and the checkpoint's own task settings.
#include <cstdio>

#include "actors/commands/commands.h"
#include "actors/env/config.h"
#include "actors/rollout/rollout.h"
#include "common/checkpoint/archive.h"
#include "common/cli/job_args.h"
#include "common/json.h"
#include "common/policy/registry.h"

namespace pianola {
namespace {

constexpr const char* kUsage =
    "usage: pianola eval --ckpt FILE (--song FILE | --builtin NAME) [--clip K | --all-clips] [--json]\n"
    "\n"
    "Plays the song with the checkpoint's policy (its mean action) and prints F1, precision, recall and\n"
    "sustain F1 per clip and averaged. Default clips: the checkpoint's own clip when the song is the one\n"
    "it was trained on, otherwise every clip of the song.\n";

int fail(const Status& st) { return command_failure("eval", st); }

struct ClipScore {
  uint32_t clip = 0;
  int steps = 0;
  env::EpisodeMetrics m;
  double ret = 0;
};

int run(int argc, char** argv) {
  std::vector<FlagSpec> flags = song_flags();
  flags.push_back({"ckpt", true, "checkpoint file (from --out of a learner, or `pianola ckpt pull`)"});
  flags.push_back({"all-clips", false, "evaluate every clip of the song"});
  flags.push_back({"json", false, "print one JSON object"});
  flags.push_back({"help", false, "show this help"});
  auto args = Args::parse(argc, argv, 2, flags, false);
  if (!args.ok()) return fail(args.status());
  if (args->has("help")) {
    std::printf("%s\n%s", kUsage, flag_help(flags, false).c_str());
    return 0;
  }
  if (!args->has("ckpt")) return fail(invalid_argument("--ckpt FILE is required"));
  const std::string path = *args->get("ckpt");
  auto bytes = read_file(path);
  if (!bytes.ok()) return fail(bytes.status());
  auto archive = decode_archive(*bytes, path);
  if (!archive.ok()) return fail(archive.status());
  auto loaded = policy::load_checkpoint_policy(*archive, path);
  if (!loaded.ok()) return fail(loaded.status());
  policy::Policy& pol = **loaded;
  auto settings = env::EnvSettings::from_key_values(archive->metadata);
  if (!settings.ok()) return fail(settings.status().with_context(path));
  auto song = song_from_args(*args);
  if (!song.ok()) return fail(song.status());
  auto traj = music::make_trajectory(*song);
  if (!traj.ok()) return fail(traj.status());
  const auto clips = music::split_clips(*traj, song->song_id);

  std::vector<uint32_t> which;
  const auto own_song = archive->get("song_id", path);
  if (args->has("clip")) {
    auto k = args->get_int("clip", 0, 0, static_cast<long long>(clips.size()) - 1);
    if (!k.ok()) return fail(k.status().with_context("the song has " + std::to_string(clips.size()) + " clips"));
    which.push_back(static_cast<uint32_t>(*k));
  } else if (!args->has("all-clips") && own_song.ok() && *own_song == song->song_id) {
    const auto own_clip = archive->get("clip_index", path);
    const long long k = std::atoll(own_clip.ok() ? own_clip->c_str() : "0");
    if (k < 0 || k >= static_cast<long long>(clips.size())) return fail(corrupt(path + ": clip_index out of range"));
    which.push_back(static_cast<uint32_t>(k));
  } else {
    for (uint32_t k = 0; k < clips.size(); ++k) which.push_back(k);
  }

  auto scene = env::build_scene(settings->scene);
  if (!scene.ok()) return fail(scene.status());
  env::PianoEnv penv(*scene, settings->task);
  if (pol.observation_dim() != penv.observation_dim() || pol.action_dim() != penv.action_dim()) {
    return fail(invalid_argument(path + ": the policy's dimensions (" + std::to_string(pol.observation_dim()) + " -> " +
                                 std::to_string(pol.action_dim()) + ") do not match the task's (" +
                                 std::to_string(penv.observation_dim()) + " -> " + std::to_string(penv.action_dim()) +
                                 ")"));
  }
  std::vector<ClipScore> scores;
  for (uint32_t k : which) {
    auto t = std::make_shared<const music::NoteTrajectory>(
        traj->slice(static_cast<int>(clips[k].start_step), static_cast<int>(clips[k].num_steps)));
    const rollout::EpisodeResult r = rollout::run_episode(penv, std::move(t), rollout::mean_actions(pol));
    ClipScore s;
    s.clip = k;
    s.m = r.metrics;
    s.steps = s.m.steps;
    s.ret = r.episode_return;
    scores.push_back(s);
  }
  env::EpisodeMetrics mean;
  for (const auto& s : scores) {
    mean.f1 += s.m.f1 / static_cast<double>(scores.size());
    mean.precision += s.m.precision / static_cast<double>(scores.size());
    mean.recall += s.m.recall / static_cast<double>(scores.size());
    mean.sustain_f1 += s.m.sustain_f1 / static_cast<double>(scores.size());
  }
  if (args->has("json")) {
    std::string j = "{\"checkpoint\":" + json_quote(path) + ",\"song\":" + json_quote(song->title) +
                    ",\"song_id\":" + json_quote(song->song_id) + ",\"clips\":[";
    for (size_t i = 0; i < scores.size(); ++i) {
      const auto& s = scores[i];
      char buf[256];
      std::snprintf(buf, sizeof buf,
                    "%s{\"clip\":%u,\"steps\":%d,\"f1\":%.6f,\"precision\":%.6f,\"recall\":%.6f,\"sustain_f1\":%.6f,"
                    "\"return\":%.4f}",
                    i ? "," : "", s.clip, s.steps, s.m.f1, s.m.precision, s.m.recall, s.m.sustain_f1, s.ret);
      j += buf;
    }
    char buf[200];
    std::snprintf(buf, sizeof buf, "],\"f1\":%.6f,\"precision\":%.6f,\"recall\":%.6f,\"sustain_f1\":%.6f}", mean.f1,
                  mean.precision, mean.recall, mean.sustain_f1);
    std::printf("%s%s\n", j.c_str(), buf);
  } else {
    std::printf("%s on %s (%zu clip%s)\n", path.c_str(), song->title.c_str(), scores.size(),
                scores.size() == 1 ? "" : "s");
    for (const auto& s : scores)
      std::printf("  clip %u: %d steps, F1 %.3f, precision %.3f, recall %.3f, sustain F1 %.3f, return %.1f\n", s.clip,
                  s.steps, s.m.f1, s.m.precision, s.m.recall, s.m.sustain_f1, s.ret);
    std::printf("mean: F1 %.3f, precision %.3f, recall %.3f, sustain F1 %.3f\n", mean.f1, mean.precision, mean.recall,
                mean.sustain_f1);
  }
  return 0;
}

}  // namespace

Command eval_command() { return {"eval", "F1 of a checkpoint's policy on a song", &run}; }

}  // namespace pianola
