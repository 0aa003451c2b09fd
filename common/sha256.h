// SHA-256 (FIPS 180-4), for checkpoint files and chunks. Incremental; an object is not thread-safe
// (use one per thread), the free function is.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string>

namespace pianola {

class Sha256 {
 public:
  Sha256();
  // Appends `data` to the message; any split of a message into updates gives the same digest.
  void update(std::span<const uint8_t> data);
  // Finishes and returns the digest; the object must not be updated afterwards.
  std::array<uint8_t, 32> finish();

 private:
  void block(const uint8_t* p);
  std::array<uint32_t, 8> h_;
  std::array<uint8_t, 64> buf_{};
  size_t used_ = 0;
  uint64_t bytes_ = 0;
};

// Lowercase hex (64 characters) of the SHA-256 of `data`, as printed by sha256sum.
std::string sha256_hex(std::span<const uint8_t> data);

}  // namespace pianola
