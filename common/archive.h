// pianola's file format for checkpoints and policies: metadata lines plus named float32 tensors,
// with a SHA-256 of the content at the end so a corrupt or truncated file is always detected.
//
// Layout (little-endian): magic "PNLARCH1"; u32 metadata bytes, metadata text ("key = value\n"
// lines, keys unique, sorted); u32 tensor count; per tensor: u16 name bytes, name, u8 rank,
// u32 dims[rank], f32 values[product]; then 32 bytes SHA-256 of everything before them.
// Torch-free: actors and `pianola eval` read policies from it without libtorch.
#pragma once

#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "common/messages.h"
#include "common/status.h"

namespace pianola {

struct Archive {
  std::map<std::string, std::string> metadata;  // e.g. "job_id" -> "j1", "learner.batch_size" -> "256"
  std::vector<Tensor> tensors;                  // names unique

  // nullptr when absent.
  const Tensor* find(const std::string& name) const;
  // The metadata value, or a not_found Status naming the key and `what`.
  Result<std::string> get(const std::string& key, const std::string& what) const;
};

std::vector<uint8_t> encode_archive(const Archive& archive);

// Parses and verifies (magic, structure, sizes, trailing hash). `what` (e.g. the file name) is
// used in errors, which name the byte offset and what is wrong, e.g. "ckpt.pnl: truncated at byte
// 1234 (tensor 'actor.fc0.weight' needs 1171456 more bytes); the file is incomplete — pull it again".
Result<Archive> decode_archive(std::span<const uint8_t> bytes, const std::string& what);

// Writes `bytes` to `path` atomically: a temporary file in the same directory, fsync, rename,
// fsync of the directory. A reader never sees a partial file.
Status write_file_atomic(const std::string& path, std::span<const uint8_t> bytes);

Result<std::vector<uint8_t>> read_file(const std::string& path);

// Key = value text, as in Archive::metadata and config files: '#' comments, blank lines ignored;
// errors name the line.
Result<std::map<std::string, std::string>> parse_key_values(const std::string& text, const std::string& what);
std::string format_key_values(const std::map<std::string, std::string>& kv);

}  // namespace pianola
