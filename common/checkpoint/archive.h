// pianola's file format for checkpoints and policies: metadata lines plus named float32 tensors,
// with a SHA-256 of the content at the end so a corrupt or truncated file is always detected.
//
// Layout (little-endian): magic "PNLARCH1"; u32 metadata bytes, metadata text ("key = value\n"
// lines, keys unique, sorted); u32 tensor count; per tensor: u16 name bytes, name, u8 rank,
// u32 dims[rank], f32 values[product]; then 32 bytes SHA-256 of everything before them.
// Torch-free: actors and `pianola eval` read policies from it without libtorch.
//
// All functions are thread-safe (no shared state); an Archive is a plain value.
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

  // The tensor called `name`, or nullptr when absent. Linear in the number of tensors.
  const Tensor* find(const std::string& name) const;
  // The metadata value, or a not_found Status naming the key and `what`.
  Result<std::string> get(const std::string& key, const std::string& what) const;
};

// The file bytes of `archive`. Preconditions (bugs, checked with PIANOLA_CHECK): metadata as for
// format_key_values; tensor names unique and at most 65535 bytes; rank at most 255; values.size()
// equal to the product of the shape (1 for rank 0).
std::vector<uint8_t> encode_archive(const Archive& archive);

// Parses and verifies (magic, structure, sizes, trailing hash). `what` (e.g. the file name) is
// used in errors, which name the byte offset and what is wrong, e.g. "ckpt.pnl: truncated at byte
// 1000 (reading tensor 'actor.fc0.weight' values at byte 43: 1170488 more bytes needed); the file
// is incomplete or damaged — pull or copy it again". Every failure is ErrorCode::kCorrupt: a file
// cut short (or with a damaged length field) says "truncated", other damage says "does not match
// its SHA-256", a file that is not an archive says so. Never allocates more than the input backs.
Result<Archive> decode_archive(std::span<const uint8_t> bytes, const std::string& what);

// Writes `bytes` to `path` atomically: a temporary file ".NAME.tmp.XXXXXX" in the same directory,
// fsync, rename, fsync of the directory. A reader never sees a partial file, and no temporary file
// is left behind on success or failure (short of a crash). The file gets mode 0644. Errors name the
// path and the errno text: not_found when the directory does not exist, internal otherwise.
Status write_file_atomic(const std::string& path, std::span<const uint8_t> bytes);

// The whole file. Errors name the path and the errno text (not_found when it does not exist).
Result<std::vector<uint8_t>> read_file(const std::string& path);

// Key = value text, as in Archive::metadata and config files: one "key = value" per line; blank
// lines and lines whose first non-blank character is '#' are ignored ('#' later in a line is part of
// the value). Keys are [A-Za-z0-9_.-]+ and unique; values are trimmed of spaces and tabs and may
// contain '=', '#' and inner spaces. A trailing '\r' (CRLF files) is ignored. Errors are
// invalid_argument and name the line: "droq.conf line 3: duplicate key 'seed' (first set on line 1);
// keep one of them".
Result<std::map<std::string, std::string>> parse_key_values(const std::string& text, const std::string& what);
// "key = value\n" lines in key order; parse_key_values gives `kv` back. Preconditions (bugs, checked
// with PIANOLA_CHECK): keys as above, values without '\n' or '\r' and without leading or trailing
// spaces (they would not survive the round trip) — validate user-provided strings before.
std::string format_key_values(const std::map<std::string, std::string>& kv);

}  // namespace pianola
