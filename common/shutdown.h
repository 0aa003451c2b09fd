// Orderly shutdown on SIGINT/SIGTERM: the handler only writes a byte to a pipe; waiting threads wake.
//
// A signal handler cannot reach an object, so the pipe's write end is the one process-wide value this
// needs; create one ShutdownSignal in main, before any thread starts, and keep it for the process.
#pragma once

#include <atomic>
#include <chrono>

namespace pianola {

class ShutdownSignal {
 public:
  ShutdownSignal();  // installs the SIGINT and SIGTERM handlers
  ~ShutdownSignal();
  ShutdownSignal(const ShutdownSignal&) = delete;
  ShutdownSignal& operator=(const ShutdownSignal&) = delete;

  // Waits up to `timeout`; returns true once shutdown was requested (by a signal or trigger()).
  bool wait_for(std::chrono::milliseconds timeout);
  // True once shutdown was requested (checks the pipe without waiting; cheap enough per step).
  bool requested() const;
  void trigger();

 private:
  int read_fd_ = -1;
  int write_fd_ = -1;
  mutable std::atomic<bool> requested_{false};
};

}  // namespace pianola
