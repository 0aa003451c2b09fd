// How the learners write the non-tensor parts of their state into checkpoint metadata, and read
// them back strictly (learner-internal; no libtorch): shapes for messages, RNG state as lowercase
// hex, counters as decimal.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace pianola::learner {

// "[256, 1144]".
std::string shape_string(const std::vector<int64_t>& shape);
std::string shape_string(const std::vector<uint32_t>& shape);
// Lowercase hex of n bytes, and back: false (out unspecified) on an odd length or another character.
std::string to_hex(const uint8_t* data, size_t n);
bool from_hex(const std::string& s, std::vector<uint8_t>& out);
// The whole of `s` as a decimal uint64 (no sign, no spaces, no overflow), else false.
bool parse_u64(const std::string& s, uint64_t& out);

}  // namespace pianola::learner
