// `pianola bench VERB`: the table of every component's benchmark (each lives in <component>/bench/);
// they print their figures as ratios against a baseline measured in the same run.
#include "cli/bench_command.h"

#include <cstdio>
#include <string>

#include "actors/bench/bench_env.h"
#include "collector/bench/bench_collector.h"
#include "common/bench/bench_transport.h"
#include "common/dataset/bench/bench_dataset.h"
#include "common/process.h"
#include "deploy/fleet/bench/bench_fleet.h"
#include "scheduler/bench/bench_scheduler.h"

namespace pianola {
namespace {

int run_bench(int argc, char** argv) {
  const std::string verb = argc >= 3 ? argv[2] : "";
  if (verb == "transport") return bench_transport_main(argc, argv);
  if (verb == "transport-peer") return bench_transport_peer_main(argc, argv);
  if (verb == "env") return bench_env_main(argc, argv);
  if (verb == "fleet") return bench_fleet_main(argc, argv);
  if (verb == "scheduler") return bench_scheduler_main(argc, argv);
  if (verb == "scheduler-workers") return bench_scheduler_workers_main(argc, argv);
  if (verb == "join") return bench_join_main(argc, argv);
  if (verb == "join-peer") return bench_join_peer_main(argc, argv);
  if (verb == "dataset") return bench_dataset_main(argc, argv);
  if (verb == "collector") return bench_collector_main(argc, argv);
  if (verb == "learner") {  // needs libtorch: lives in pianola-learner
    const Status st = exec_sibling("pianola-learner", argv);
    std::fprintf(stderr, "pianola bench: %s\n", st.message().c_str());
    return 1;
  }
  std::fprintf(stderr,
               "usage: pianola bench transport|env|learner|fleet|scheduler|join|dataset|collector [--json] [--help]\n"
               "  transport  transitions/s over DDS for every vendor pairing, against ddsperf\n"
               "  env        piano env control steps/s on one core, against raw MuJoCo stepping\n"
               "  learner    DroQ updates/s and FLOP/s, against a large single-thread GEMM\n"
               "  fleet      one learner + N actors end to end: env steps/s, learner idle, inference\n"
               "  scheduler  lease grants/s, grant latency, RSS, DB size for 100..10,000 virtual workers,\n"
               "             against raw SQLite durable commits/s\n"
               "  join       join time of N actor processes and the monitor's CPU while watching them,\n"
               "             against bare DDS discovery of N writers\n"
               "  dataset    RP1M++ shards: bytes per step, write MB/s against a raw HDF5 write,\n"
               "             read and window-sampler rates\n"
               "  collector  a DAgger collector's env steps/s against a plain actor's on the same clip\n");
  return 2;
}

}  // namespace

Command bench_command() {
  return {"bench", "benchmarks (transport, env, learner, fleet, scheduler, join, dataset, collector)", &run_bench};
}

}  // namespace pianola
