// Small non-cryptographic hashes for ids and seeds (SHA-256 for content integrity is in sha256.h).
#pragma once

#include <cstdint>
#include <string_view>

namespace pianola {

// 64-bit FNV-1a, fed incrementally. Stable across runs and machines (ids, seeds).
class Fnv1a64 {
 public:
  void add(std::string_view bytes) {
    for (unsigned char c : bytes) h_ = (h_ ^ c) * kPrime;
  }
  // The 8 bytes of v, least significant first.
  void add_u64(uint64_t v) {
    for (int i = 0; i < 8; ++i) h_ = (h_ ^ ((v >> (8 * i)) & 0xff)) * kPrime;
  }
  uint64_t value() const { return h_; }

 private:
  static constexpr uint64_t kPrime = 1099511628211ull;
  uint64_t h_ = 14695981039346656037ull;  // offset basis
};

inline uint64_t fnv1a64(std::string_view bytes) {
  Fnv1a64 h;
  h.add(bytes);
  return h.value();
}

// splitmix64's finalizer: spreads the bits of x (for deriving independent seeds).
inline uint64_t splitmix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

}  // namespace pianola
