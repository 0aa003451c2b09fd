#include "collector/collector.h"

#include <memory>

#include "actors/worker/actor.h"
#include "collector/dagger_sink.h"

namespace pianola::collector {

Status run_collector(Bus& bus, const CollectorOptions& o, ShutdownSignal& shutdown) {
  auto sink = std::make_shared<DaggerSink>(o.collector_id);
  actor::ActorOptions ao;
  ao.job_id = o.job_id;
  ao.actor_id = o.collector_id;
  ao.eval_every = o.eval_every;
  ao.max_episodes = o.max_episodes;
  ao.job_wait_s = o.job_wait_s;
  ao.sink = sink;
  return actor::run_actor(bus, ao, shutdown);
}

Status run_leased_collector(Bus& bus, const LeasedCollectorOptions& o, ShutdownSignal& shutdown) {
  actor::LeasedActorOptions lo;
  lo.actor_id = o.collector_id;
  lo.eval_every = o.eval_every;
  lo.job_wait_s = o.job_wait_s;
  lo.role = WorkerRole::kCollector;
  lo.kinds = {JobKind::kDagger};
  lo.make_sink = [id = o.collector_id] { return std::make_shared<DaggerSink>(id); };
  return actor::run_leased_actor(bus, lo, shutdown);
}

}  // namespace pianola::collector
