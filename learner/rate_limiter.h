// Samples-per-insert rate limiting (Reverb's idea, STYLE.md point 10): holds the learner's
// update-to-data ratio at a target by telling the sampler when it may take another batch.
//
// After min_size_to_sample inserts, sampling is allowed while
//   samples - inserts * samples_per_insert <= error_buffer
// where samples counts sampled items (batch size per update). Inserts are never refused: actors are
// not slowed by the learner (DDS keep-all gives back-pressure only if the learner stops reading).
// Thread-safe; wait_to_sample blocks (condition variable, no polling) until allowed, a timeout, or
// close().
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>

namespace pianola::learner {

class SamplesPerInsertLimiter {
 public:
  SamplesPerInsertLimiter(double samples_per_insert, int64_t min_size_to_sample, double error_buffer);

  void record_insert(int64_t n = 1);
  // True if a batch of `n` items may be sampled now (and records it); false otherwise.
  bool try_sample(int64_t n);
  // Blocks until a batch of `n` may be sampled (records it and returns true), the timeout passes or
  // close() is called (false). Time spent blocked is added to blocked_seconds().
  bool wait_to_sample(int64_t n, std::chrono::milliseconds timeout);
  void close();

  int64_t inserts() const;
  int64_t samples() const;
  double blocked_seconds() const;  // total time wait_to_sample waited: the learner's idle time

 private:
  bool allowed_locked(int64_t n) const;
  const double spi_;
  const int64_t min_size_;
  const double error_buffer_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  int64_t inserts_ = 0, samples_ = 0;
  double blocked_s_ = 0;
  bool closed_ = false;
};

}  // namespace pianola::learner
