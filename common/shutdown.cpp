#include "common/shutdown.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <unistd.h>

namespace pianola {

namespace {
std::atomic<int> g_signal_fd{-1};  // write end of the current ShutdownSignal's pipe

void on_signal(int) {
  const int fd = g_signal_fd.load();
  if (fd >= 0) {
    const char b = 1;
    [[maybe_unused]] auto n = ::write(fd, &b, 1);
  }
}
}  // namespace

ShutdownSignal::ShutdownSignal() {
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC | O_NONBLOCK) == 0) {
    read_fd_ = fds[0];
    write_fd_ = fds[1];
  }
  g_signal_fd.store(write_fd_);
  struct sigaction sa {};
  sa.sa_handler = &on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

ShutdownSignal::~ShutdownSignal() {
  g_signal_fd.store(-1);
  signal(SIGINT, SIG_DFL);
  signal(SIGTERM, SIG_DFL);
  if (read_fd_ >= 0) ::close(read_fd_);
  if (write_fd_ >= 0) ::close(write_fd_);
}

bool ShutdownSignal::wait_for(std::chrono::milliseconds timeout) {
  if (requested_.load()) return true;
  pollfd p{read_fd_, POLLIN, 0};
  const int rc = ::poll(&p, 1, static_cast<int>(timeout.count()));
  if (rc > 0) requested_.store(true);
  return requested_.load();
}

bool ShutdownSignal::requested() const {
  if (requested_.load()) return true;
  pollfd p{read_fd_, POLLIN, 0};
  if (::poll(&p, 1, 0) > 0) requested_.store(true);
  return requested_.load();
}

void ShutdownSignal::trigger() {
  requested_.store(true);
  on_signal(0);
}

}  // namespace pianola
