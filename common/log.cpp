#include "common/log.h"

#include <unistd.h>

#include <cstdio>
#include <ctime>
#include <string>

namespace pianola {

namespace {
const char* level_name(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug: return "debug";
    case LogLevel::kInfo: return "info";
    case LogLevel::kWarn: return "warn";
    case LogLevel::kError: return "error";
  }
  return "?";
}
}  // namespace

void log_line(LogLevel level, std::string_view component, std::string_view message) {
  const auto now = std::chrono::system_clock::now();
  const std::time_t secs = std::chrono::system_clock::to_time_t(now);
  const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000;
  std::tm tm{};
  localtime_r(&secs, &tm);
  char stamp[32];
  std::snprintf(stamp, sizeof stamp, "%02d:%02d:%02d.%03d", tm.tm_hour, tm.tm_min, tm.tm_sec, static_cast<int>(ms));
  std::string line;
  line.reserve(message.size() + component.size() + 32);
  line.append(stamp).append(" ").append(level_name(level)).append(" ");
  line.append(component).append(": ").append(message).append("\n");
  // One write(2) per line keeps lines from different threads and processes whole.
  [[maybe_unused]] const auto n = ::write(STDERR_FILENO, line.data(), line.size());
}

bool LogRateLimiter::log(LogLevel level, std::string_view component, std::string_view message) {
  uint64_t held_back = 0;
  {
    std::lock_guard lock(mu_);
    const auto now = std::chrono::steady_clock::now();
    if (now - window_start_ >= period_) {
      window_start_ = now;
      in_window_ = 0;
    }
    if (in_window_ >= burst_) {
      ++suppressed_since_last_;
      ++suppressed_total_;
      return false;
    }
    ++in_window_;
    held_back = suppressed_since_last_;
    suppressed_since_last_ = 0;
  }
  if (held_back == 0) {
    log_line(level, component, message);
  } else {
    log_line(level, component,
             std::string(message) + " (" + std::to_string(held_back) + " similar lines held back)");
  }
  return true;
}

uint64_t LogRateLimiter::suppressed_total() const {
  std::lock_guard lock(mu_);
  return suppressed_total_;
}

}  // namespace pianola
