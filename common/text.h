// Small text helpers shared by commands and stores: parsing counts and printing sizes.
#pragma once

#include <cstdint>
#include <string>

#include "common/status.h"

namespace pianola {

// `text` as a whole number >= 0; kInvalidArgument naming `what` otherwise.
Result<uint64_t> parse_u64(const std::string& text, const std::string& what);

// "512 B", "1.5 KiB", "3.2 MiB", "1.25 GiB".
std::string human_bytes(uint64_t n);

}  // namespace pianola
