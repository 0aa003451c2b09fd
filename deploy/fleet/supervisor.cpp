#include "deploy/fleet/supervisor.h"

#include <algorithm>
#include <cstdio>
#include <signal.h>

namespace pianola {

void Supervisor::add(std::string name, std::vector<std::string> argv, std::string log_path, int tier) {
  Child c;
  c.name = std::move(name);
  c.argv = std::move(argv);
  c.log = std::move(log_path);
  c.tier = tier;
  children_.push_back(std::move(c));
}

Status Supervisor::start(Child& c) {
  ChildProcess::Options o;
  o.log_path = c.log;
  auto p = ChildProcess::spawn(c.argv, o);
  if (!p.ok()) return p.status().with_context("starting " + c.name);
  c.proc = std::move(p).value();
  c.started = Clock::now();
  return Status::success();
}

Status Supervisor::start_all() {
  for (auto& c : children_) {
    if (c.proc) continue;
    if (Status st = start(c); !st.ok()) {
      stop_all();
      return st;
    }
  }
  return Status::success();
}

void Supervisor::poll() {
  const auto now = Clock::now();
  for (auto& c : children_) {
    if (c.proc) {
      auto rc = c.proc->wait(std::chrono::milliseconds(0));
      if (!rc) continue;
      c.proc.reset();
      const bool quick = now - c.started < std::chrono::seconds(10);
      c.backoff = quick ? std::clamp(c.backoff * 2, std::chrono::seconds(1), std::chrono::seconds(30))
                        : std::chrono::seconds(0);
      c.next_start = now + c.backoff;
      std::fprintf(stderr, "%s: %s exited with %d; restarting it%s (log: %s)\n", who_.c_str(), c.name.c_str(), *rc,
                   c.backoff.count() ? (" in " + std::to_string(c.backoff.count()) + " s").c_str() : "", c.log.c_str());
    }
    if (!c.proc && now >= c.next_start) {
      ++c.restarts;
      if (Status st = start(c); !st.ok()) {
        std::fprintf(stderr, "%s: %s\n", who_.c_str(), st.message().c_str());
        c.next_start = now + std::chrono::seconds(5);
      }
    }
  }
}

void Supervisor::stop_all(std::chrono::seconds grace) {
  int top = 0;
  for (const auto& c : children_) top = std::max(top, c.tier);
  for (int tier = top; tier >= 0; --tier) {
    for (auto& c : children_)
      if (c.tier == tier && c.proc) c.proc->signal(SIGTERM);
    for (auto& c : children_) {
      if (c.tier != tier || !c.proc) continue;
      if (!c.proc->wait(grace)) {
        std::fprintf(stderr, "%s: %s did not stop within %lld s; killing it\n", who_.c_str(), c.name.c_str(),
                     static_cast<long long>(grace.count()));
        c.proc->signal(SIGKILL);
        (void)c.proc->wait(std::chrono::seconds(5));
      }
      c.proc.reset();
    }
  }
}

int Supervisor::restarts() const {
  int n = 0;
  for (const auto& c : children_) n += c.restarts;
  return n;
}

size_t Supervisor::running() const {
  return static_cast<size_t>(
      std::count_if(children_.begin(), children_.end(), [](const Child& c) { return c.proc.has_value(); }));
}

}  // namespace pianola
