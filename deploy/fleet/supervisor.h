// Supervised child processes for the local launchers (`pianola up`, `pianola agent`): started in
// order, restarted when they exit on their own (with a back-off for a child that keeps dying), and
// stopped by SIGTERM in reverse dependency order (workers before the services they report to).
#pragma once

#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "common/process.h"
#include "common/status.h"

namespace pianola {

class Supervisor {
 public:
  explicit Supervisor(std::string who) : who_(std::move(who)) {}
  ~Supervisor() { stop_all(); }
  Supervisor(const Supervisor&) = delete;
  Supervisor& operator=(const Supervisor&) = delete;

  // Adds a child (not started yet). `tier` orders stopping: higher tiers stop first. stdout and
  // stderr go to `log_path` (appended).
  void add(std::string name, std::vector<std::string> argv, std::string log_path, int tier);
  // Starts every child not running, in the order added; on a failure stops those started.
  Status start_all();
  // Restarts children that exited: at once the first time, then after a back-off that doubles
  // (1 s .. 30 s) while a child keeps dying within 10 s of its start. Logs each exit.
  void poll();
  // SIGTERM to every running child of the highest tier, wait (up to `grace`, then SIGKILL), and so
  // on down to tier 0.
  void stop_all(std::chrono::seconds grace = std::chrono::seconds(20));

  int restarts() const;
  size_t running() const;

 private:
  using Clock = std::chrono::steady_clock;
  struct Child {
    std::string name;
    std::vector<std::string> argv;
    std::string log;
    int tier = 0;
    std::optional<ChildProcess> proc;
    int restarts = 0;
    Clock::time_point started{}, next_start{};
    std::chrono::seconds backoff{0};
  };
  Status start(Child& c);

  std::string who_;
  std::vector<Child> children_;
};

}  // namespace pianola
