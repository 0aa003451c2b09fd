// `pianola bench learner`: DroQ updates/s at the reference sizes on random batches, and the FLOP/s
// they achieve against a 2048 x 2048 float GEMM (torch::mm, the same thread count) measured in the
// same run, alternating with it in rounds so that both see the same machine load.
#include "learner/bench/bench_learner.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <vector>

#include <torch/types.h>
#include <torch/utils.h>

#include "common/cli/args.h"
#include "common/json.h"
#include "learner/blas_info.h"
#include "learner/droq.h"

namespace pianola::learner {
namespace {

using Clock = std::chrono::steady_clock;

constexpr const char* kUsage =
    "usage: pianola bench learner [--seconds S] [--threads N] [--json]\n"
    "\n"
    "Runs DroQ updates at the reference sizes (obs 1144, action 39, batch 256, MLP 256x3, 2 critics,\n"
    "dropout 0.01 + LayerNorm) on seeded random batches and, alternating with them in rounds, a\n"
    "2048 x 2048 float matrix multiply (torch::mm) on the same number of threads. Prints updates/s,\n"
    "the time of one update, the FLOP/s the updates achieve (matrix-multiply FLOPs of one update x\n"
    "updates/s) and their ratio to the GEMM's FLOP/s. Target: ratio >= 0.6.\n";

const std::vector<FlagSpec> kFlags = {
    {"seconds", true, "total measuring time (default 10)"},
    {"threads", true, "intra-op threads for libtorch (default 1)"},
    {"json", false, "print one JSON object"},
    {"help", false, "show this help"},
};

constexpr double kTargetRatio = 0.6;
constexpr int kGemmSize = 2048;

int fail(const Status& st) {
  std::fprintf(stderr, "pianola bench learner: %s\n", st.message().c_str());
  return st.code() == ErrorCode::kInvalidArgument ? 2 : 1;
}

Batch random_batch(int size, int obs_dim, int act_dim, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::bernoulli_distribution key(0.1);
  Batch b;
  b.size = size;
  b.obs_dim = obs_dim;
  b.act_dim = act_dim;
  auto fill_obs = [&](std::vector<float>& v) {
    v.resize(static_cast<size_t>(size) * static_cast<size_t>(obs_dim));
    for (size_t i = 0; i < v.size(); ++i) {
      const bool goal = static_cast<int>(i % static_cast<size_t>(obs_dim)) < kGoalDim;
      v[i] = goal ? (key(rng) ? 1.f : 0.f) : u(rng);
    }
  };
  fill_obs(b.obs);
  fill_obs(b.next_obs);
  b.action.resize(static_cast<size_t>(size) * static_cast<size_t>(act_dim));
  for (float& a : b.action) a = u(rng);
  b.reward.resize(static_cast<size_t>(size));
  for (float& r : b.reward) r = u(rng);
  b.not_done.assign(static_cast<size_t>(size), 1.f);
  return b;
}

}  // namespace

int bench_learner_main(int argc, char** argv) {
  auto args = Args::parse(argc, argv, 3, kFlags, false);
  if (!args.ok()) return fail(args.status());
  if (args->has("help")) {
    std::printf("%s\n%s", kUsage, flag_help(kFlags, false).c_str());
    return 0;
  }
  auto seconds = args->get_double("seconds", 10.0);
  if (!seconds.ok()) return fail(seconds.status());
  if (!(*seconds > 0)) return fail(invalid_argument("--seconds must be > 0"));
  auto threads = args->get_int("threads", 1, 1, 1024);
  if (!threads.ok()) return fail(threads.status());

  DroqConfig config;  // the reference sizes are the defaults
  config.threads = static_cast<int>(*threads);
  DroqAgent agent(config, kObservationDim, kActionDim, 1);  // sets the thread count and malloc tuning

  std::mt19937_64 rng(12345);
  std::vector<Batch> batches;
  for (int i = 0; i < 4; ++i) batches.push_back(random_batch(config.batch_size, kObservationDim, kActionDim, rng));
  const torch::Tensor ga = torch::rand({kGemmSize, kGemmSize}), gb = torch::rand({kGemmSize, kGemmSize});

  size_t next_batch = 0;
  auto run_updates = [&](int n) {
    for (int i = 0; i < n; ++i) (void)agent.update(batches[next_batch++ % batches.size()]);
  };
  torch::Tensor sink;
  auto run_gemms = [&](int n) {
    for (int i = 0; i < n; ++i) sink = torch::mm(ga, gb);
  };
  // Warm up both (first-touch allocations, BLAS buffers), then size the rounds to ~0.5 s each.
  auto t0 = Clock::now();
  run_updates(3);
  const double update_guess = std::chrono::duration<double>(Clock::now() - t0).count() / 3;
  t0 = Clock::now();
  run_gemms(1);
  const double gemm_guess = std::chrono::duration<double>(Clock::now() - t0).count();
  const int update_block = std::max(1, static_cast<int>(0.5 / std::max(update_guess, 1e-6)));
  const int gemm_block = std::max(1, static_cast<int>(0.25 / std::max(gemm_guess, 1e-6)));

  double update_s = 0, gemm_s = 0;
  long updates = 0, gemms = 0;
  const auto deadline = Clock::now() + std::chrono::duration<double>(*seconds);
  while (Clock::now() < deadline || updates == 0) {
    auto a = Clock::now();
    run_updates(update_block);
    auto b = Clock::now();
    run_gemms(gemm_block);
    auto c = Clock::now();
    update_s += std::chrono::duration<double>(b - a).count();
    gemm_s += std::chrono::duration<double>(c - b).count();
    updates += update_block;
    gemms += gemm_block;
  }
  const double updates_per_s = static_cast<double>(updates) / update_s;
  const double flops = agent.flops_per_update();
  const double achieved = flops * updates_per_s;
  const double gemm_flops = 2.0 * kGemmSize * kGemmSize * kGemmSize * static_cast<double>(gemms) / gemm_s;
  const double ratio = achieved / gemm_flops;
  const BlasInfo blas = blas_info();
  if (args->has("json")) {
    std::printf(
        "{\"blas\":%s,\"blas_core\":%s,\"blas_warning\":%s,\"threads\":%lld,\"device\":\"%s\",\"updates\":%ld,"
        "\"updates_per_s\":%.3f,\"ms_per_update\":%.3f,"
        "\"flops_per_update\":%.0f,\"update_gflops\":%.3f,\"gemm_gflops\":%.3f,\"ratio\":%.4f,"
        "\"targets\":{\"ratio_min\":%.1f}}\n",
        json_quote(blas.config).c_str(), json_quote(blas.core).c_str(), json_quote(blas.warning).c_str(), *threads,
        agent.device().c_str(), updates, updates_per_s, 1e3 / updates_per_s, flops, achieved / 1e9, gemm_flops / 1e9,
        ratio, kTargetRatio);
  } else {
    std::printf("DroQ at obs %d, action %d, batch %d, MLP %dx%d, %d critics; %lld thread(s), %s; %ld updates\n",
                kObservationDim, kActionDim, config.batch_size, config.hidden, config.layers, config.num_critics,
                *threads, agent.device().c_str(), updates);
    std::printf("updates:          %8.2f /s  (%.2f ms per update)\n", updates_per_s, 1e3 / updates_per_s);
    std::printf("update FLOP/s:    %8.2f GFLOP/s  (%.3f GFLOP of matrix multiplies per update)\n", achieved / 1e9,
                flops / 1e9);
    std::printf("GEMM %d^2:      %8.2f GFLOP/s  (torch::mm, same threads)\n", kGemmSize, gemm_flops / 1e9);
    std::printf("update / GEMM:    %8.3f  (target >= %.1f)\n", ratio, kTargetRatio);
    std::printf("BLAS:             %s\n", blas.summary().c_str());
    if (!blas.warning.empty()) std::printf("BLAS warning:     %s\n", blas.warning.c_str());
  }
  return 0;
}

}  // namespace pianola::learner
