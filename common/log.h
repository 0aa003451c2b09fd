// Plain line logging to stderr, and a rate limiter for lines that bad input could flood.
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <string_view>

namespace pianola {

enum class LogLevel { kDebug, kInfo, kWarn, kError };

// Writes "HH:MM:SS.mmm LEVEL component: message" to stderr as one write (thread-safe).
void log_line(LogLevel level, std::string_view component, std::string_view message);

// Lets at most `burst` lines through per `period`; counts the rest and reports how many were held
// back on the next line it lets through. Thread-safe.
class LogRateLimiter {
 public:
  explicit LogRateLimiter(int burst = 5, std::chrono::milliseconds period = std::chrono::seconds(10))
      : burst_(burst), period_(period) {}

  // Logs the line if the budget allows; returns whether it did.
  bool log(LogLevel level, std::string_view component, std::string_view message);
  uint64_t suppressed_total() const;

 private:
  const int burst_;
  const std::chrono::milliseconds period_;
  mutable std::mutex mu_;
  std::chrono::steady_clock::time_point window_start_{};
  int in_window_ = 0;
  uint64_t suppressed_since_last_ = 0;
  uint64_t suppressed_total_ = 0;
};

}  // namespace pianola
