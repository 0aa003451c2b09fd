// SHA-256 (FIPS 180-4), for checkpoint files and chunks, computed by OpenSSL's libcrypto: the
// hand-written transform it replaced was 2.9-7.3x slower on a 64 MiB buffer in the same run (2-core
// EPYC VM, 2026-12-16; libcrypto uses the CPU's SHA extensions), and DDS Security needs the library
// anyway. Incremental; an object is not thread-safe (use one per thread), the free function is.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

namespace pianola {

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  // Appends `data` to the message; any split of a message into updates gives the same digest.
  void update(std::span<const uint8_t> data);
  // Finishes and returns the digest; the object must not be updated afterwards.
  std::array<uint8_t, 32> finish();

 private:
  struct Context;
  std::unique_ptr<Context> ctx_;
};

// Lowercase hex (64 characters) of the SHA-256 of `data`, as printed by sha256sum.
std::string sha256_hex(std::span<const uint8_t> data);

}  // namespace pianola
