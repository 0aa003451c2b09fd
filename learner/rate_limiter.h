// Samples-per-insert rate limiting (Reverb's idea, STYLE.md point 10): holds the learner's
// update-to-data ratio at a target by telling the sampler when it may take another batch.
//
// After min_size_to_sample inserts, a batch of n items may be sampled while
//   (samples + n) - (inserts - min_size_to_sample) * samples_per_insert <= error_buffer
// where samples counts sampled items (batch size per update). As in Reverb's SampleToInsertRatio,
// the credit is counted from the min_size_to_sample-th insert on, so the end of the warm-up does not
// release a burst of min_size x spi catch-up samples (the reference trains at UTD 1 from the end of
// warm-up on). With samples_per_insert 256, batch 256 and error_buffer 0: exactly one batch per insert
// after the warm-up, the first one at the (min_size + 1)-th insert; error_buffer 256 also allows one
// batch at the min_size-th.
//
// The insert side (Reverb limits both): insert_limit() is how many inserts the ratio allows after
// the samples taken so far, min_size + ceil(samples / samples_per_insert) + insert_slack. The
// learner publishes it to its actors as an InsertCredit (learner/service.cpp) and they hold back
// beyond it (actors/worker/actor.cpp), so that neither side outruns the other: in steady state
// updates / (inserts - min_size) stays within insert_slack inserts of the configured ratio. The
// limiter itself never refuses an insert (a transition already sent is always trained on).
// Thread-safe; wait_to_sample blocks (condition variable, no polling) until allowed, a timeout, or
// close(). After close() nothing may be sampled any more.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>

namespace pianola::learner {

class SamplesPerInsertLimiter {
 public:
  // samples_per_insert > 0, min_size_to_sample >= 1, error_buffer >= 0 (PIANOLA_CHECK).
  SamplesPerInsertLimiter(double samples_per_insert, int64_t min_size_to_sample, double error_buffer,
                          int64_t insert_slack = 0);

  void record_insert(int64_t n = 1);
  // True if a batch of `n` items may be sampled now (and records it); false otherwise.
  bool try_sample(int64_t n);
  // Blocks until a batch of `n` may be sampled (records it and returns true), the timeout passes or
  // close() is called (false). Time spent blocked is added to blocked_seconds().
  bool wait_to_sample(int64_t n, std::chrono::milliseconds timeout);
  void close();

  int64_t inserts() const;
  int64_t samples() const;
  // min_size + ceil(samples / samples_per_insert) + insert_slack: inserts the ratio allows now.
  int64_t insert_limit() const;
  int64_t min_size_to_sample() const { return min_size_; }
  int64_t insert_slack() const { return insert_slack_; }
  // Total time wait_to_sample has waited, including waits still in progress: the learner's idle time.
  double blocked_seconds() const;

 private:
  bool allowed_locked(int64_t n) const;
  const double spi_;
  const int64_t min_size_;
  const double error_buffer_;
  const int64_t insert_slack_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  int64_t inserts_ = 0, samples_ = 0;
  double blocked_s_ = 0;
  bool closed_ = false;
  // Waits in progress: their number and the sum of their start times (seconds on steady_clock).
  int active_waiters_ = 0;
  double active_start_sum_s_ = 0;
};

}  // namespace pianola::learner
