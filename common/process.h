// Child processes: spawn with captured stdout, wait, signal. Used by benchmarks, tests and the
// local fleet supervisor.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <sys/types.h>
#include <utility>
#include <vector>

#include "common/status.h"

namespace pianola {

class ChildProcess {
 public:
  struct Options {
    std::vector<std::pair<std::string, std::string>> env;  // added to (or replacing in) the environment
    bool capture_stdout = false;                           // else inherits (or goes to log_path)
    std::string log_path;  // non-empty: stderr (and stdout unless captured) are appended to this file
  };

  // Starts argv[0] (a path) with argv. The child gets its own process group.
  static Result<ChildProcess> spawn(const std::vector<std::string>& argv, const Options& options);

  ChildProcess(ChildProcess&& other) noexcept;
  ChildProcess& operator=(ChildProcess&& other) noexcept;
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  ~ChildProcess();  // kills (SIGKILL) and reaps a child still running

  pid_t pid() const { return pid_; }
  void signal(int sig) const;
  // Reads all captured stdout until EOF (call before wait when capturing).
  std::string read_stdout();
  // Waits up to `timeout`; returns the exit code (128 + signal for a signalled child), or nullopt
  // on timeout.
  std::optional<int> wait(std::chrono::milliseconds timeout);

 private:
  ChildProcess(pid_t pid, int out_fd) : pid_(pid), out_fd_(out_fd) {}
  pid_t pid_ = -1;
  int out_fd_ = -1;
  bool reaped_ = false;
};

// This machine's host name ("unknown" if it cannot be read).
std::string host_name();

// Wall-clock time in seconds since the Unix epoch (for timestamps on the wire and on disk).
double unix_now();

// User + system CPU seconds a process used so far, from /proc/PID/stat (0 if it cannot be read).
double process_cpu_s(pid_t pid);
// A process's resident set in kB, from /proc/PID/status (0 if it cannot be read).
uint64_t process_rss_kb(pid_t pid);

// Path of the running executable (/proc/self/exe).
std::string self_executable();

// Path of `name` in the running executable's directory (e.g. pianola-learner next to pianola).
std::string sibling_executable(const std::string& name);

// Replaces this process with sibling_executable(name) run with argv (argv[0] is replaced by the
// sibling's path). Returns only on failure, with a Status naming the path and the reason.
Status exec_sibling(const std::string& name, char** argv);

}  // namespace pianola
