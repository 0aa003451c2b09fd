#include "learner/rate_limiter.h"

#include <cmath>

#include "common/status.h"

namespace pianola::learner {
namespace {

double now_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

}  // namespace

SamplesPerInsertLimiter::SamplesPerInsertLimiter(double samples_per_insert, int64_t min_size_to_sample,
                                                 double error_buffer, int64_t insert_slack)
    : spi_(samples_per_insert),
      min_size_(min_size_to_sample),
      error_buffer_(error_buffer),
      insert_slack_(insert_slack) {
  PIANOLA_CHECK(samples_per_insert > 0, "samples_per_insert must be > 0");
  PIANOLA_CHECK(min_size_to_sample >= 1, "min_size_to_sample must be >= 1");
  PIANOLA_CHECK(error_buffer >= 0, "error_buffer must be >= 0");
  PIANOLA_CHECK(insert_slack >= 0, "insert_slack must be >= 0");
}

bool SamplesPerInsertLimiter::allowed_locked(int64_t n) const {
  if (closed_ || inserts_ < min_size_) return false;
  const double credit = static_cast<double>(inserts_ - min_size_) * spi_;
  return static_cast<double>(samples_ + n) - credit <= error_buffer_;
}

void SamplesPerInsertLimiter::record_insert(int64_t n) {
  PIANOLA_CHECK(n >= 0, "record_insert of a negative count");
  {
    std::lock_guard<std::mutex> lock(mu_);
    inserts_ += n;
  }
  cv_.notify_all();
}

bool SamplesPerInsertLimiter::try_sample(int64_t n) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!allowed_locked(n)) return false;
  samples_ += n;
  return true;
}

bool SamplesPerInsertLimiter::wait_to_sample(int64_t n, std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mu_);
  if (allowed_locked(n)) {
    samples_ += n;
    return true;
  }
  if (closed_) return false;
  const double start = now_s();
  ++active_waiters_;
  active_start_sum_s_ += start;
  const bool ok = cv_.wait_for(lock, timeout, [&] { return closed_ || allowed_locked(n); }) && !closed_;
  --active_waiters_;
  active_start_sum_s_ -= start;
  if (active_waiters_ == 0) active_start_sum_s_ = 0;  // no rounding drift across waits
  blocked_s_ += now_s() - start;
  if (ok) samples_ += n;
  return ok;
}

void SamplesPerInsertLimiter::close() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    closed_ = true;
  }
  cv_.notify_all();
}

int64_t SamplesPerInsertLimiter::inserts() const {
  std::lock_guard<std::mutex> lock(mu_);
  return inserts_;
}

int64_t SamplesPerInsertLimiter::insert_limit() const {
  std::lock_guard<std::mutex> lock(mu_);
  return min_size_ + static_cast<int64_t>(std::ceil(static_cast<double>(samples_) / spi_)) + insert_slack_;
}

int64_t SamplesPerInsertLimiter::samples() const {
  std::lock_guard<std::mutex> lock(mu_);
  return samples_;
}

double SamplesPerInsertLimiter::blocked_seconds() const {
  std::lock_guard<std::mutex> lock(mu_);
  return blocked_s_ + (active_waiters_ > 0 ? active_waiters_ * now_s() - active_start_sum_s_ : 0.0);
}

}  // namespace pianola::learner
