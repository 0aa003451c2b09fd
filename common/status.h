// pianola's one error style for recoverable failures (STYLE.md, point 4).
//
// A `Status` is either ok or carries a message that says what happened, where (file, field, offset,
// peer) and what to do. `Result<T>` is a value or a failed Status. Bugs are not Statuses: they are
// checked with PIANOLA_CHECK, which aborts with the location. Vendor exceptions and return codes are
// converted at the DDS boundary and never escape a component.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <utility>
#include <variant>

namespace pianola {

enum class ErrorCode {
  kOk = 0,
  kInvalidArgument,  // bad flag, bad config field, malformed input file
  kNotFound,         // missing file, unknown topic or job
  kUnavailable,      // a DDS peer or service is not there (yet)
  kTimeout,          // waited and gave up
  kCorrupt,          // data failed a hash or structural check
  kInternal,         // a vendor call failed for a reason we cannot name better
};

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(ErrorCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status success() { return {}; }
  bool ok() const { return code_ == ErrorCode::kOk; }
  ErrorCode code() const { return code_; }
  const std::string& message() const { return message_; }

  // Prepends context ("reading song.mid: " + message), keeping the code.
  Status with_context(const std::string& context) const {
    if (ok()) return *this;
    return {code_, context + ": " + message_};
  }

 private:
  ErrorCode code_ = ErrorCode::kOk;
  std::string message_;
};

inline Status invalid_argument(std::string m) { return {ErrorCode::kInvalidArgument, std::move(m)}; }
inline Status not_found(std::string m) { return {ErrorCode::kNotFound, std::move(m)}; }
inline Status unavailable(std::string m) { return {ErrorCode::kUnavailable, std::move(m)}; }
inline Status timeout_error(std::string m) { return {ErrorCode::kTimeout, std::move(m)}; }
inline Status corrupt(std::string m) { return {ErrorCode::kCorrupt, std::move(m)}; }
inline Status internal_error(std::string m) { return {ErrorCode::kInternal, std::move(m)}; }

template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}         // NOLINT: implicit by design
  Result(Status status) : status_(std::move(status)) {  // NOLINT: implicit by design
    if (status_.ok()) status_ = internal_error("Result constructed from an ok Status without a value");
  }

  bool ok() const { return value_.has_value(); }
  const Status& status() const { return status_; }
  T& value() & { return *value_; }
  const T& value() const& { return *value_; }
  T&& value() && { return std::move(*value_); }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }
  T& operator*() { return *value_; }
  const T& operator*() const { return *value_; }

 private:
  std::optional<T> value_;
  Status status_;
};

[[noreturn]] inline void check_failed(const char* expr, const char* file, int line, const char* msg) {
  std::fprintf(stderr, "pianola: internal check failed: %s at %s:%d%s%s\n", expr, file, line, msg[0] ? ": " : "", msg);
  std::abort();
}

}  // namespace pianola

// Always-on assertion for bugs (never for bad input).
#define PIANOLA_CHECK(expr, ...)                                                     \
  do {                                                                               \
    if (!(expr)) ::pianola::check_failed(#expr, __FILE__, __LINE__, "" __VA_ARGS__); \
  } while (0)

// Early return of a failed Status.
#define PIANOLA_RETURN_IF_ERROR(expr) \
  do {                                \
    ::pianola::Status _st = (expr);   \
    if (!_st.ok()) return _st;        \
  } while (0)
