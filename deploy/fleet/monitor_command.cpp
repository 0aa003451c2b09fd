// `pianola monitor`: a live terminal view of a fleet (thin main over deploy/fleet/monitor.h). Subscribes only.
#include <cstdio>
#include <poll.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

#include "common/cli/args.h"
#include "common/cli/job_args.h"
#include "common/dds/bus.h"
#include "common/dds/topics.h"
#include "common/process.h"
#include "common/shutdown.h"
#include "deploy/fleet/commands.h"
#include "deploy/fleet/monitor.h"

namespace pianola {
namespace {

constexpr const char* kUsage =
    "usage: pianola monitor [--interval S] [--job ID] [--once [--json] [--wait S]] [DDS flags]\n"
    "\n"
    "A live view of the fleet on this DDS domain, redrawn every --interval seconds (default 1): the\n"
    "scheduler's queue depth and failures, per job the learner's env steps, updates/s, replay size,\n"
    "actors attached, their steps/s, policy-version lag, idle fraction and F1 / return sparklines,\n"
    "actors and nodes. It only subscribes: starting or stopping it changes nothing in the fleet.\n"
    "\n"
    "Keys: s  sort by job / F1 / steps/s / lag    1-9  focus the Nth job    a  all jobs    q  quit\n"
    "\n"
    "--once listens for --wait seconds (default 3) and prints one snapshot (--json: for scripts).\n";

int fail(const Status& st) { return command_failure("monitor", st); }

// Raw, non-echoing keyboard input while the view runs; restored on destruction.
class RawKeys {
 public:
  RawKeys() {
    if (!isatty(STDIN_FILENO) || tcgetattr(STDIN_FILENO, &saved_) != 0) return;
    termios raw = saved_;
    raw.c_lflag &= ~static_cast<tcflag_t>(ICANON | ECHO);
    raw.c_cc[VMIN] = 0;
    raw.c_cc[VTIME] = 0;
    active_ = tcsetattr(STDIN_FILENO, TCSANOW, &raw) == 0;
  }
  ~RawKeys() {
    if (active_) tcsetattr(STDIN_FILENO, TCSANOW, &saved_);
  }
  RawKeys(const RawKeys&) = delete;
  RawKeys& operator=(const RawKeys&) = delete;
  // The next key pressed within `ms`, or 0.
  char next(int ms) const {
    if (!active_) return 0;
    pollfd p{STDIN_FILENO, POLLIN, 0};
    if (::poll(&p, 1, ms) <= 0) return 0;
    char c = 0;
    return ::read(STDIN_FILENO, &c, 1) == 1 ? c : 0;
  }
  bool active() const { return active_; }

 private:
  termios saved_{};
  bool active_ = false;
};

int terminal_width() {
  winsize w{};
  if (ioctl(STDOUT_FILENO, TIOCGWINSZ, &w) == 0 && w.ws_col > 20) return w.ws_col;
  return 120;
}

int run(int argc, char** argv) {
  const std::vector<FlagSpec> flags = {
      {"interval", true, "seconds between redraws (default 1)"},
      {"job", true, "focus this job"},
      {"once", false, "print one snapshot and exit"},
      {"json", false, "with --once: the snapshot as JSON"},
      {"wait", true, "with --once: seconds to listen first (default 3)"},
      {"help", false, "show this help"},
  };
  auto parsed = parse_command("monitor", argc, argv, 2, flags, kUsage);
  if (auto* code = std::get_if<int>(&parsed)) return *code;
  const Args* args = &std::get<Args>(parsed);
  auto interval = args->get_double("interval", 1.0);
  auto wait = args->get_double("wait", 3.0);
  for (const Status& st : {interval.status(), wait.status()})
    if (!st.ok()) return fail(st);
  if (!(*interval >= 0.1 && *interval <= 3600)) return fail(invalid_argument("--interval must be in [0.1, 3600] s"));
  if (!(*wait >= 0 && *wait <= 3600)) return fail(invalid_argument("--wait must be in [0, 3600] s"));
  if (args->has("json") && !args->has("once")) return fail(invalid_argument("--json goes with --once"));

  BusOptions bo = args->bus_options();
  bo.participant_name = process_id("monitor");
  auto bus = Bus::open(bo);
  if (!bus.ok()) return fail(bus.status());
  MonitorModel model;
  std::vector<Subscription> subs;
  auto watch = [&]<class T>(std::string_view topic) -> Status {
    const TopicSpec* spec = find_topic(topic);
    SubscribeOptions<T> so;
    so.qos = monitoring_qos(spec->profile);
    auto s = (*bus)->subscribe<T>(
        topic, [&model](const T& sample) { model.on(sample, unix_now()); }, so);
    if (!s.ok()) return s.status();
    subs.push_back(std::move(s).value());
    return Status::success();
  };
  for (const Status& st :
       {watch.operator()<LearnerTelemetry>(topics::kLearnerTelemetry),
        watch.operator()<ActorTelemetry>(topics::kActorTelemetry), watch.operator()<EpisodeStats>(topics::kEpisodes),
        watch.operator()<SchedulerTelemetry>(topics::kSchedulerTelemetry),
        watch.operator()<Heartbeat>(topics::kHeartbeats)})
    if (!st.ok()) return fail(st);

  ShutdownSignal shutdown;
  MonitorView view;
  view.focus = args->get_or("job", "");
  if (args->has("once")) {
    shutdown.wait_for(std::chrono::milliseconds(static_cast<long long>(*wait * 1000)));
    view.width = terminal_width();
    std::printf("%s\n", args->has("json") ? model.json(unix_now()).c_str() : model.render(view, unix_now()).c_str());
    return 0;
  }
  RawKeys keys;
  const int period_ms = static_cast<int>(*interval * 1000);
  while (!shutdown.requested()) {
    view.width = terminal_width();
    const std::string screen = model.render(view, unix_now());
    // Home, clear, draw: plain ANSI, so it works over ssh and in any terminal.
    std::printf("\033[H\033[2J%s\npianola monitor on domain %u, sort: %s%s%s  (s sort, 1-9 focus, a all, q quit)\n",
                screen.c_str(), bo.domain, sort_name(view.sort),
                view.focus.empty() ? "" : ", focus: ", view.focus.c_str());
    std::fflush(stdout);
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(period_ms);
    while (std::chrono::steady_clock::now() < until && !shutdown.requested()) {
      const char c = keys.active() ? keys.next(100) : 0;
      if (!keys.active()) shutdown.wait_for(std::chrono::milliseconds(100));
      if (c == 'q') return 0;
      if (c == 's') {
        view.sort = static_cast<MonitorSort>((static_cast<int>(view.sort) + 1) % 4);
        break;
      }
      if (c == 'a') {
        view.focus.clear();
        break;
      }
      if (c >= '1' && c <= '9') {
        const auto ids = model.jobs(view.sort, unix_now());
        const size_t n = static_cast<size_t>(c - '1');
        if (n < ids.size()) view.focus = ids[n];
        break;
      }
    }
  }
  return 0;
}

}  // namespace

Command monitor_command() { return {"monitor", "a live terminal view of the fleet (subscribes only)", &run}; }

}  // namespace pianola
