// `pianola bench transport`: transitions/s and MB/s over loopback DDS for every vendor pairing, with
// Cyclone's own `ddsperf` measured in the same run at the same payload size as the baseline: one
// sample is one TransitionBatch of the actors' default size, so ddsperf sends samples of its size.
//
// Each measurement runs a writer and a reader as separate processes (this binary, hidden verb
// `bench transport-peer`), so the figures include what a real actor -> learner link pays:
// conversion to wire types, serialization, loopback UDP, deserialization, validation.
#include "common/bench/bench_transport.h"

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <regex>
#include <thread>
#include <unistd.h>

#include "common/cli/args.h"
#include "common/dds/bus.h"
#include "common/dds/dds_config.h"
#include "common/json.h"
#include "common/process.h"
#include "common/shutdown.h"

namespace pianola {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: pianola bench transport [--seconds S] [--json] [--paths cc,ff,cf,fc] [--batch N] [--domain N]\n"
    "\n"
    "Measures transitions/s and MB/s for Cyclone->Cyclone (cc), Fast DDS->Fast DDS (ff) and both mixed\n"
    "directions (cf: Cyclone writer, Fast DDS reader; fc: the reverse), each writer and reader a\n"
    "separate process on loopback, every transition checked. Transitions travel as an actor sends\n"
    "them, in TransitionBatch samples of N steps. Baseline: Cyclone's ddsperf pub/sub with samples of\n"
    "the same size as one batch, in the same run.\n";

const std::vector<FlagSpec> kFlags = {
    {"seconds", true, "measurement time per path (default 4)"},
    {"json", false, "print one JSON object"},
    {"paths", true, "comma-separated subset of cc,ff,cf,fc (default all)"},
    {"batch", true, "transitions per sample, 1..64 (default 32, what an actor sends)"},
    {"help", false, "show this help"},
};

// A transition with the exact sizes an actor sends. The fields the reader checks encode the step;
// the writer updates just those in place, as ddsperf reuses its sample (the benchmark measures the
// transport, not the making of observations).
void stamp(Transition& t, uint32_t step) {
  t.step = step;
  t.state[7] = static_cast<float>((step + 7) % 1000) * 1e-3f;
  t.next_state[kStateDim - 1] = static_cast<float>((step + kStateDim) % 1000) * 1e-3f;
  t.action[3] = static_cast<float>((step * 7 + 3) % 200) * 0.01f - 1.0f;
  t.reward = static_cast<float>(step % 100) * 0.01f;
}

Transition make_transition(uint32_t step) {
  Transition t;
  t.job_id = "bench-job";
  t.actor_id = "bench-actor";
  t.episode = 1;
  t.policy_version = 1;
  t.state.resize(kStateDim);
  t.next_state.resize(kStateDim);
  t.action.resize(kActionDim);
  for (int i = 0; i < kStateDim; ++i) {
    t.state[i] = static_cast<float>(i % 1000) * 1e-3f;
    t.next_state[i] = static_cast<float>((i + 1) % 1000) * 1e-3f;
  }
  for (int i = 0; i < kActionDim; ++i) t.action[i] = static_cast<float>(i % 200) * 0.01f - 0.5f;
  stamp(t, step);
  return t;
}

bool check_transition(const Transition& t) {
  if (t.state.size() != static_cast<size_t>(kStateDim) || t.action.size() != static_cast<size_t>(kActionDim))
    return false;
  const uint32_t s = t.step;
  return t.state[7] == static_cast<float>((s + 7) % 1000) * 1e-3f &&
         t.next_state[kStateDim - 1] == static_cast<float>((s + kStateDim) % 1000) * 1e-3f &&
         t.action[3] == static_cast<float>((s * 7 + 3) % 200) * 0.01f - 1.0f &&
         t.reward == static_cast<float>(s % 100) * 0.01f && t.state[8] == 8e-3f && t.job_id == "bench-job";
}

TransitionBatch make_batch(int n) {
  TransitionBatch b;
  b.job_id = "bench-job";
  b.actor_id = "bench-actor";
  b.transitions.assign(static_cast<size_t>(n), make_transition(0));
  return b;
}

size_t batch_wire_bytes(int n) {
  const TransitionBatch b = make_batch(n);
  return detail::serialized_size(TypeId::kTransitionBatch, &b);
}

// What sending the full observation pair and the action as floats would cost.
constexpr size_t kNaiveTransitionBytes = (2 * kObservationDim + kActionDim) * sizeof(float);

double number_after(const std::string& text, const std::string& key) {
  const auto pos = text.find("\"" + key + "\":");
  if (pos == std::string::npos) return -1;
  return std::atof(text.c_str() + pos + key.size() + 3);
}

// ---- peers ---------------------------------------------------------------------------------------

int run_writer(const BusOptions& bo, const std::string& topic, double seconds, int batch) {
  auto bus = Bus::open(bo);
  if (!bus.ok()) return std::fprintf(stderr, "%s\n", bus.status().message().c_str()), 1;
  auto pub = (*bus)->publisher<TransitionBatch>(topic, qos_spec(QosProfile::kTransitions));
  if (!pub.ok()) return std::fprintf(stderr, "%s\n", pub.status().message().c_str()), 1;
  if (!pub->wait_for_readers(1, std::chrono::seconds(20)))
    return std::fprintf(stderr, "writer: no reader matched\n"), 1;
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // let the reader's side of the match settle
  // One batch of consecutive steps per write, as an actor sends them.
  TransitionBatch b = make_batch(batch);
  uint64_t written = 0;
  const auto start = Clock::now();
  const auto end = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  while (Clock::now() < end) {
    for (int i = 0; i < batch; ++i) stamp(b.transitions[static_cast<size_t>(i)], static_cast<uint32_t>(written + i));
    if (Status st = pub->write(b); !st.ok()) return std::fprintf(stderr, "writer: %s\n", st.message().c_str()), 1;
    written += static_cast<uint64_t>(batch);
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  // Keep the writer alive until every sample is acknowledged (reliable: unacked samples need us),
  // then a little longer for the reader to hand the last ones to its callback.
  if (!pub->wait_for_acks(std::chrono::seconds(60)))
    std::fprintf(stderr, "writer: not all samples acknowledged in 60 s\n");
  std::this_thread::sleep_for(std::chrono::seconds(1));
  std::printf("{\"written\":%llu,\"seconds\":%.6f}\n", static_cast<unsigned long long>(written), elapsed);
  return 0;
}

int run_reader(const BusOptions& bo, const std::string& topic, double seconds) {
  ShutdownSignal stop;  // before the bus starts its threads
  auto bus = Bus::open(bo);
  if (!bus.ok()) return std::fprintf(stderr, "%s\n", bus.status().message().c_str()), 1;
  std::mutex mu;
  uint64_t received = 0, bad = 0, out_of_order = 0;
  int64_t last_step = -1;
  Clock::time_point first{}, last{};
  SubscribeOptions<TransitionBatch> so;
  so.qos = qos_spec(QosProfile::kTransitions);
  auto sub = (*bus)->subscribe<TransitionBatch>(
      topic,
      [&](const TransitionBatch& b) {
        const auto now = Clock::now();
        std::lock_guard lock(mu);
        if (received == 0) first = now;
        last = now;
        for (const Transition& t : b.transitions) {
          ++received;
          if (!check_transition(t)) ++bad;
          if (static_cast<int64_t>(t.step) != last_step + 1) {
            if (out_of_order == 0)
              std::fprintf(stderr, "reader: step %u after %lld (%llu received)\n", t.step,
                           static_cast<long long>(last_step), static_cast<unsigned long long>(received));
            ++out_of_order;
          }
          last_step = t.step;
        }
      },
      so);
  if (!sub.ok()) return std::fprintf(stderr, "%s\n", sub.status().message().c_str()), 1;
  // Done on SIGTERM (sent once the writer has exited, which it does when every sample is
  // acknowledged), when data stopped for 20 s after it started (longer than any repair stall seen),
  // or when the run is long over.
  const auto give_up =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds + 80));
  for (;;) {
    const bool stopping = stop.wait_for(std::chrono::milliseconds(100));
    std::lock_guard lock(mu);
    const auto now = Clock::now();
    if (stopping || (received > 0 && now - last > std::chrono::seconds(20))) break;
    if (now > give_up) break;
  }
  std::lock_guard lock(mu);
  const double span = received > 1 ? std::chrono::duration<double>(last - first).count() : 0;
  std::printf("{\"received\":%llu,\"bad\":%llu,\"out_of_order\":%llu,\"dropped\":%llu,\"seconds\":%.6f}\n",
              static_cast<unsigned long long>(received), static_cast<unsigned long long>(bad),
              static_cast<unsigned long long>(out_of_order), static_cast<unsigned long long>(sub->dropped()), span);
  return 0;
}

int run_peer(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3,
                          {{"role", true, ""}, {"topic", true, ""}, {"seconds", true, ""}, {"batch", true, ""}}, true);
  if (!args.ok()) return std::fprintf(stderr, "%s\n", args.status().message().c_str()), 2;
  auto seconds = args->get_double("seconds", 4);
  if (!seconds.ok()) return 2;
  auto batch = args->get_int("batch", kDefaultTransitionBatch, 1, kMaxTransitionBatch);
  if (!batch.ok()) return 2;
  const std::string role = args->get_or("role", "");
  const std::string topic = args->get_or("topic", "bench/transitions");
  BusOptions bo = args->bus_options();
  bo.participant_name = "bench-" + role;
  if (role == "writer") return run_writer(bo, topic, *seconds, static_cast<int>(*batch));
  if (role == "reader") return run_reader(bo, topic, *seconds);
  return 2;
}

// ---- orchestration -------------------------------------------------------------------------------

struct PathResult {
  std::string name;
  bool ok = false;
  std::string error;
  double per_s = 0, mb_per_s = 0;  // transitions (ddsperf: samples) per second
  uint64_t received = 0, written = 0, bad = 0, out_of_order = 0;
};

PathResult measure_path(const std::string& name, Vendor writer_vendor, Vendor reader_vendor, uint32_t domain,
                        double seconds, int batch, size_t batch_bytes) {
  PathResult r;
  r.name = name;
  const std::string exe = self_executable();
  const std::string topic = "bench/transitions/" + std::to_string(::getpid()) + "/" + name;
  auto peer = [&](const char* role, Vendor v) {
    return ChildProcess::spawn(
        {exe, "bench", "transport-peer", "--role", role, "--topic", topic, "--seconds", std::to_string(seconds),
         "--batch", std::to_string(batch), "--dds", std::string(vendor_name(v)), "--domain", std::to_string(domain)},
        {{}, true, {}});
  };
  auto reader = peer("reader", reader_vendor);
  if (!reader.ok()) return r.error = reader.status().message(), r;
  auto writer = peer("writer", writer_vendor);
  if (!writer.ok()) return r.error = writer.status().message(), r;
  const std::string wout = writer->read_stdout();
  const auto wrc = writer->wait(std::chrono::seconds(120));
  reader->signal(SIGTERM);  // the writer is gone: every sample it wrote was acknowledged (or it said not)
  const std::string rout = reader->read_stdout();
  const auto rrc = reader->wait(std::chrono::seconds(120));
  if (wrc != 0 || rrc != 0) {
    r.error = "peer failed (writer exit " + std::to_string(wrc.value_or(-1)) + ", reader exit " +
              std::to_string(rrc.value_or(-1)) + ")";
    return r;
  }
  r.written = static_cast<uint64_t>(number_after(wout, "written"));
  r.received = static_cast<uint64_t>(number_after(rout, "received"));
  r.bad = static_cast<uint64_t>(number_after(rout, "bad"));
  r.out_of_order = static_cast<uint64_t>(number_after(rout, "out_of_order"));
  const double span = number_after(rout, "seconds");
  r.per_s = span > 0 ? static_cast<double>(r.received) / span : 0;
  r.mb_per_s = r.per_s / batch * static_cast<double>(batch_bytes) / 1e6;
  r.ok = r.received == r.written && r.bad == 0 && r.out_of_order == 0;
  if (!r.ok)
    r.error = "lost or damaged samples: wrote " + std::to_string(r.written) + ", got " + std::to_string(r.received) +
              " (" + std::to_string(r.bad) + " bad, " + std::to_string(r.out_of_order) + " out of order)";
  return r;
}

// Cyclone's ddsperf: `sub` and `pub size N` as two processes, same loopback config; the sub's
// per-second "rate X kS/s" lines, averaged after the first second.
PathResult measure_ddsperf(uint32_t domain, double seconds, size_t payload) {
  PathResult r;
  r.name = "ddsperf";
  char cfg_path[] = "/tmp/pianola-ddsperf-XXXXXX";
  const int fd = ::mkstemp(cfg_path);
  if (fd < 0) return r.error = "mkstemp failed", r;
  const std::string cfg = cyclone_loopback_config(32);
  [[maybe_unused]] auto n = ::write(fd, cfg.data(), cfg.size());
  ::close(fd);
  const ChildProcess::Options opt{{{"CYCLONEDDS_URI", std::string("file://") + cfg_path}}, true, {}};
  const std::string dur = std::to_string(static_cast<int>(seconds + 2));
  const std::string ddsperf = "/usr/bin/ddsperf";
  auto sub = ChildProcess::spawn({ddsperf, "-i", std::to_string(domain), "-D", dur, "sub"}, opt);
  if (!sub.ok()) return ::unlink(cfg_path), r.error = sub.status().message() + " (install cyclonedds-tools)", r;
  auto pub = ChildProcess::spawn(
      {ddsperf, "-i", std::to_string(domain), "-D", dur, "pub", "size", std::to_string(payload)}, opt);
  if (!pub.ok()) return ::unlink(cfg_path), r.error = pub.status().message(), r;
  const std::string out = sub->read_stdout();
  pub->read_stdout();
  sub->wait(std::chrono::seconds(30));
  pub->wait(std::chrono::seconds(30));
  ::unlink(cfg_path);
  static const std::regex line_re(R"(size \d+ total (\d+) lost (\d+) delta \d+ lost \d+ rate ([0-9.]+) kS/s)");
  std::vector<double> rates;
  uint64_t lost = 0;
  for (auto it = std::sregex_iterator(out.begin(), out.end(), line_re); it != std::sregex_iterator(); ++it) {
    rates.push_back(std::stod((*it)[3]) * 1e3);
    r.received = std::stoull((*it)[1]);
    lost = std::stoull((*it)[2]);
  }
  if (rates.size() < 2) return r.error = "ddsperf printed no rates:\n" + out, r;
  double sum = 0;
  for (size_t i = 1; i < rates.size(); ++i) sum += rates[i];
  r.per_s = sum / static_cast<double>(rates.size() - 1);
  r.mb_per_s = r.per_s * static_cast<double>(payload) / 1e6;
  r.ok = lost == 0;
  if (!r.ok) r.error = "ddsperf reported " + std::to_string(lost) + " lost samples";
  return r;
}

int run_bench_transport(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3, kFlags, true);
  if (!args.ok()) return std::fprintf(stderr, "pianola bench transport: %s\n", args.status().message().c_str()), 2;
  if (args->has("help")) return std::printf("%s\n%s", kUsage, flag_help(kFlags, true).c_str()), 0;
  auto seconds = args->get_double("seconds", 4);
  if (!seconds.ok()) return std::fprintf(stderr, "%s\n", seconds.status().message().c_str()), 2;
  const std::string paths = args->get_or("paths", "cc,ff,cf,fc");
  const uint32_t domain = args->bus_options().domain;
  const bool json = args->has("json");
  auto batch_arg = args->get_int("batch", kDefaultTransitionBatch, 1, kMaxTransitionBatch);
  if (!batch_arg.ok())
    return std::fprintf(stderr, "pianola bench transport: %s\n", batch_arg.status().message().c_str()), 2;
  const int batch = static_cast<int>(*batch_arg);
  const size_t batch_bytes = batch_wire_bytes(batch);
  // Per transition: the batch's bytes shared out (its ids and sequence headers included).
  const double wire_bytes = static_cast<double>(batch_bytes) / batch;

  if (!json)
    std::printf(
        "payload: %d transitions per sample, %zu bytes on the wire (CDR), %.0f per transition; %zu as full "
        "obs+next_obs+action floats\n",
        batch, batch_bytes, wire_bytes, kNaiveTransitionBytes);
  const PathResult base = measure_ddsperf(domain, *seconds, batch_bytes);
  if (!json)
    std::printf("%-26s %12.0f samples/s %9.1f MB/s  %s\n", "ddsperf (baseline)", base.per_s, base.mb_per_s,
                base.ok ? "" : base.error.c_str());
  // And at the size of one transition: how many transitions/s a bare one-sample-per-transition
  // stream would move, the other way to read "the same payload size".
  const size_t one_bytes = batch_wire_bytes(1);
  const PathResult single = batch > 1 ? measure_ddsperf(domain, *seconds, one_bytes) : base;
  if (!json && batch > 1)
    std::printf("%-26s %12.0f samples/s %9.1f MB/s  %s\n", ("ddsperf at " + std::to_string(one_bytes) + " B").c_str(),
                single.per_s, single.mb_per_s, single.ok ? "" : single.error.c_str());
  struct Spec {
    const char* code;
    const char* label;
    Vendor w, r;
  };
  const Spec specs[] = {{"cc", "cyclone->cyclone", Vendor::kCyclone, Vendor::kCyclone},
                        {"ff", "fastdds->fastdds", Vendor::kFastDds, Vendor::kFastDds},
                        {"cf", "cyclone->fastdds", Vendor::kCyclone, Vendor::kFastDds},
                        {"fc", "fastdds->cyclone", Vendor::kFastDds, Vendor::kCyclone}};
  std::vector<PathResult> results;
  std::map<std::string, double> rate;
  for (const auto& s : specs) {
    if (paths.find(s.code) == std::string::npos) continue;
    PathResult pr = measure_path(s.code, s.w, s.r, domain, *seconds, batch, batch_bytes);
    pr.name = s.label;
    rate[s.code] = pr.per_s;
    if (!json)
      std::printf("%-26s %12.0f samples/s %9.1f MB/s  %10.0f transitions/s %s\n", s.label, pr.per_s / batch,
                  pr.mb_per_s, pr.per_s, pr.ok ? "" : pr.error.c_str());
    results.push_back(pr);
  }
  const double cc = rate.count("cc") ? rate["cc"] : 0;
  // Samples against samples of the same size.
  const double ratio_cc = base.per_s > 0 ? cc / batch / base.per_s : 0;
  const double ratio_cc_single = single.per_s > 0 ? cc / single.per_s : 0;  // transitions against samples
  const double bytes_ratio = wire_bytes / static_cast<double>(kNaiveTransitionBytes);
  bool all_ok = base.ok && single.ok;
  for (const auto& pr : results) all_ok = all_ok && pr.ok;
  if (json) {
    std::printf(
        "{\"batch\":%d,\"sample_bytes\":%zu,\"payload_bytes\":%.1f,\"naive_bytes\":%zu,\"bytes_ratio\":%.4f,"
        "\"baseline\":{\"name\":\"ddsperf\",\"samples_per_s\":%.1f,\"mb_per_s\":%.2f,\"ok\":%s},\"paths\":[",
        batch, batch_bytes, wire_bytes, kNaiveTransitionBytes, bytes_ratio, base.per_s, base.mb_per_s,
        base.ok ? "true" : "false");
    for (size_t i = 0; i < results.size(); ++i) {
      const auto& pr = results[i];
      std::printf(
          "%s{\"name\":%s,\"per_s\":%.1f,\"samples_per_s\":%.1f,\"mb_per_s\":%.2f,\"written\":%llu,"
          "\"received\":%llu,\"ok\":%s,\"ratio_to_ddsperf\":%.3f,\"ratio_to_cyclone\":%.3f%s}",
          i ? "," : "", json_quote(pr.name).c_str(), pr.per_s, pr.per_s / batch, pr.mb_per_s,
          static_cast<unsigned long long>(pr.written), static_cast<unsigned long long>(pr.received),
          pr.ok ? "true" : "false", base.per_s > 0 ? pr.per_s / batch / base.per_s : 0, cc > 0 ? pr.per_s / cc : 0,
          pr.ok ? "" : (",\"error\":" + json_quote(pr.error)).c_str());
    }
    std::printf(
        "],\"ratio_cyclone_to_ddsperf\":%.3f,\"ddsperf_one_transition\":{\"sample_bytes\":%zu,\"samples_per_s\":%.1f,"
        "\"ok\":%s},\"ratio_cyclone_transitions_to_ddsperf_one_transition\":%.3f}\n",
        ratio_cc, one_bytes, single.per_s, single.ok ? "true" : "false", ratio_cc_single);
  } else {
    std::printf("\ncyclone / ddsperf (samples/s, same sample size): %.2f (target >= 0.80)\n", ratio_cc);
    if (batch > 1)
      std::printf("cyclone transitions/s / ddsperf samples/s at one transition's size: %.2f\n", ratio_cc_single);
    for (const char* code : {"ff", "cf", "fc"})
      if (rate.count(code) && cc > 0) std::printf("%s / cyclone: %.2f (target >= 0.50)\n", code, rate[code] / cc);
    std::printf("bytes per transition / naive: %.3f (target <= 0.25)\n", bytes_ratio);
  }
  return all_ok ? 0 : 1;
}

}  // namespace

int bench_transport_main(int argc, char** argv) { return run_bench_transport(argc, argv); }
int bench_transport_peer_main(int argc, char** argv) { return run_peer(argc, argv); }

}  // namespace pianola
