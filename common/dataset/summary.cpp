#include "common/dataset/summary.h"

#include <algorithm>
#include <cstdio>
#include <set>
#include <sys/stat.h>
#include <unordered_set>

#include "common/dataset/dataset.h"
#include "common/json.h"

namespace pianola::dataset {
namespace {

F1Distribution distribution(std::vector<float> values) {
  F1Distribution d;
  d.count = values.size();
  if (values.empty()) return d;
  std::sort(values.begin(), values.end());
  const size_t n = values.size();
  d.min = values.front();
  d.max = values.back();
  d.median = n % 2 ? values[n / 2] : (double{values[n / 2 - 1]} + values[n / 2]) / 2;
  double sum = 0;
  for (float v : values) {
    sum += v;
    d.above_075 += v > 0.75f ? 1 : 0;
    d.above_05 += v > 0.5f ? 1 : 0;
  }
  d.mean = sum / static_cast<double>(n);
  d.above_075 /= static_cast<double>(n);
  d.above_05 /= static_cast<double>(n);
  return d;
}

uint64_t file_bytes(const std::string& path) {
  struct stat st {};
  return ::stat(path.c_str(), &st) == 0 ? static_cast<uint64_t>(st.st_size) : 0;
}

// Accumulates shards into a summary.
struct Accumulator {
  DatasetSummary s;
  std::map<std::pair<std::string, uint32_t>, ClipSummary> clips;
  std::unordered_set<std::string> seen;  // clip + id
  std::vector<float> f1;

  void add(const Shard& shard) {
    const ShardInfo& info = shard.info;
    ++s.shards;
    s.bytes += file_bytes(shard.path);
    auto [it, fresh] = clips.try_emplace({info.clip.song_id, info.clip.index});
    ClipSummary& c = it->second;
    if (fresh) c = {info.song.song_id, info.song.title, info.clip.index, 0, 0, 0, info.expert_job_id, info.expert_f1};
    ++c.shards;
    for (const Trajectory& t : shard.trajectories) {
      if (!seen.insert(info.clip.song_id + "\n" + std::to_string(info.clip.index) + "\n" + t.id).second) {
        ++s.duplicates;
        continue;
      }
      ++c.trajectories;
      c.steps += static_cast<uint64_t>(t.steps);
      f1.push_back(t.f1);
      ++s.rounds[t.round];
      s.expert_trajectories += t.expert_acted ? 1 : 0;
      s.terminal += t.terminal ? 1 : 0;
    }
  }

  DatasetSummary finish() {
    std::set<std::string> songs;
    std::vector<float> expert;
    for (auto& [key, c] : clips) {
      songs.insert(c.song_id);
      expert.push_back(c.expert_f1);
      s.trajectories += c.trajectories;
      s.steps += c.steps;
      s.clips_list.push_back(c);
    }
    s.songs = songs.size();
    s.clips = clips.size();
    s.f1 = distribution(std::move(f1));
    s.expert_f1 = distribution(std::move(expert));
    return std::move(s);
  }
};

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string distribution_json(const F1Distribution& d) {
  return "{\"count\":" + std::to_string(d.count) + ",\"min\":" + num(d.min) + ",\"median\":" + num(d.median) +
         ",\"mean\":" + num(d.mean) + ",\"max\":" + num(d.max) + ",\"above_0.75\":" + num(d.above_075) +
         ",\"above_0.5\":" + num(d.above_05) + "}";
}

std::string distribution_text(const F1Distribution& d) {
  return "min " + num(d.min) + ", median " + num(d.median) + ", mean " + num(d.mean) + ", max " + num(d.max) +
         "; > 0.75: " + num(100 * d.above_075) + " %, > 0.5: " + num(100 * d.above_05) + " %";
}

// "0 (expert warm-up): 5 trajectories; 1..15 (students): 15 trajectories" (--json has each round).
std::string rounds_text(const std::map<uint32_t, uint64_t>& rounds) {
  uint64_t warm_up = 0, students = 0;
  uint32_t first = 0, last = 0;
  for (const auto& [round, count] : rounds) {
    if (round == 0) {
      warm_up = count;
      continue;
    }
    if (students == 0) first = round;
    last = round;
    students += count;
  }
  std::string out = "0 (expert warm-up): " + std::to_string(warm_up) + " trajectories";
  if (students == 0) return out;
  const std::string range = first == last ? std::to_string(first) : std::to_string(first) + ".." + std::to_string(last);
  return out + "; " + range + " (students): " + std::to_string(students) + " trajectories";
}

}  // namespace

Result<DatasetSummary> summarize(const std::vector<std::string>& paths) {
  auto files = list_shards(paths);
  if (!files.ok()) return files.status();
  Accumulator acc;
  for (const std::string& file : *files) {
    auto shard = read_shard(file);
    if (!shard.ok()) return shard.status();
    acc.add(*shard);
  }
  return acc.finish();
}

std::string summary_json(const DatasetSummary& s) {
  std::string out = "{\"shards\":" + std::to_string(s.shards) + ",\"trajectories\":" + std::to_string(s.trajectories) +
                    ",\"steps\":" + std::to_string(s.steps) + ",\"bytes\":" + std::to_string(s.bytes) +
                    ",\"bytes_per_step\":" + num(s.steps ? static_cast<double>(s.bytes) / s.steps : 0) +
                    ",\"duplicates\":" + std::to_string(s.duplicates) + ",\"songs\":" + std::to_string(s.songs) +
                    ",\"clips\":" + std::to_string(s.clips) +
                    ",\"expert_trajectories\":" + std::to_string(s.expert_trajectories) +
                    ",\"terminal\":" + std::to_string(s.terminal) + ",\"f1\":" + distribution_json(s.f1) +
                    ",\"expert_f1\":" + distribution_json(s.expert_f1) + ",\"rounds\":{";
  for (auto it = s.rounds.begin(); it != s.rounds.end(); ++it)
    out += (it == s.rounds.begin() ? "\"" : ",\"") + std::to_string(it->first) + "\":" + std::to_string(it->second);
  out += "},\"per_clip\":[";
  for (size_t i = 0; i < s.clips_list.size(); ++i) {
    const ClipSummary& c = s.clips_list[i];
    out += (i ? ",{" : "{") + std::string("\"song_id\":") + json_quote(c.song_id) +
           ",\"title\":" + json_quote(c.title) + ",\"clip\":" + std::to_string(c.clip_index) +
           ",\"shards\":" + std::to_string(c.shards) + ",\"trajectories\":" + std::to_string(c.trajectories) +
           ",\"steps\":" + std::to_string(c.steps) + ",\"expert_job_id\":" + json_quote(c.expert_job_id) +
           ",\"expert_f1\":" + num(c.expert_f1) + "}";
  }
  return out + "]}";
}

std::string summary_text(const DatasetSummary& s, size_t max_clips) {
  std::string out;
  out += "shards        " + std::to_string(s.shards) + " (" + num(static_cast<double>(s.bytes) / 1e6) + " MB, " +
         num(s.steps ? static_cast<double>(s.bytes) / s.steps : 0) + " bytes per step)\n";
  out += "songs, clips  " + std::to_string(s.songs) + ", " + std::to_string(s.clips) + "\n";
  out += "trajectories  " + std::to_string(s.trajectories) + " (" + std::to_string(s.expert_trajectories) +
         " by the expert, " + std::to_string(s.terminal) + " ended in failure" +
         (s.duplicates ? ", " + std::to_string(s.duplicates) + " duplicates skipped" : "") + ")\n";
  out += "steps         " + std::to_string(s.steps) + "\n";
  out += "rounds        " + rounds_text(s.rounds) + "\n";
  out += "F1            " + distribution_text(s.f1) + "\n";
  out += "expert F1     " + distribution_text(s.expert_f1) + " (per clip)\n";
  for (size_t i = 0; i < s.clips_list.size() && i < max_clips; ++i) {
    const ClipSummary& c = s.clips_list[i];
    out += "  " + c.song_id + " clip " + std::to_string(c.clip_index) + " (" + c.title +
           "): " + std::to_string(c.trajectories) + " trajectories, " + std::to_string(c.steps) + " steps, " +
           std::to_string(c.shards) + " shard(s), expert " + c.expert_job_id + " F1 " + num(c.expert_f1) + "\n";
  }
  if (s.clips_list.size() > max_clips)
    out += "  ... " + std::to_string(s.clips_list.size() - max_clips) + " more clips (--json lists all)\n";
  return out;
}

}  // namespace pianola::dataset
