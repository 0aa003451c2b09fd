// Typed publish/subscribe over plain C++ value types, on Cyclone DDS or Fast DDS chosen at run time.
//
// One Bus per process (STYLE.md, point 8): created in main, it owns the DDS participant; publishers
// and subscriptions are created from it and must be destroyed before it. Processes on different
// vendors talk to each other on the wire. Received samples are validated (common/dds/validate.h) and,
// optionally, checked by an `accept` predicate; rejected samples are counted and logged at a limited
// rate with the writer's GUID, never delivered.
//
// Thread safety: a Bus, Publisher and Subscription may be used from any thread. Callbacks run on a
// vendor thread, one at a time per subscription; a callback that blocks holds back its reader, which
// for keep-all topics holds back the writers (back-pressure).
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "common/dds/backend.h"
#include "common/dds/bus_options.h"
#include "common/dds/qos.h"
#include "common/dds/topics.h"
#include "common/dds/validate.h"
#include "common/log.h"
#include "common/messages.h"
#include "common/status.h"

namespace pianola {

template <class T>
class Publisher {
 public:
  Publisher() = default;
  explicit Publisher(std::unique_ptr<detail::RawWriter> raw) : raw_(std::move(raw)) {}

  // Writes one sample. Reliable keep-all topics block while the readers' histories are full, up to
  // the profile's max_blocking_s, then return a timeout Status.
  Status write(const T& sample) {
    PIANOLA_CHECK(raw_ != nullptr, "write on an empty Publisher");
    return raw_->write(&sample);
  }
  int matched_readers() const { return raw_ ? raw_->matched_readers() : 0; }
  // Waits until every matched reliable reader has acknowledged every sample written so far (so a
  // writer that exits after it loses nothing); false if that took longer than `timeout`.
  bool wait_for_acks(std::chrono::milliseconds timeout) {
    return raw_ != nullptr && raw_->wait_for_acks(static_cast<double>(timeout.count()) / 1000.0);
  }
  // Waits (sleeping between checks of the vendor's match status) until at least n readers matched.
  bool wait_for_readers(int n, std::chrono::milliseconds timeout) const;
  explicit operator bool() const { return raw_ != nullptr; }

 private:
  std::unique_ptr<detail::RawWriter> raw_;
};

// Counters of one subscription. Read with relaxed loads; they only grow.
struct SubscriptionStats {
  std::atomic<uint64_t> delivered{0};
  std::atomic<uint64_t> invalid{0};   // failed validate()
  std::atomic<uint64_t> rejected{0};  // failed the subscriber's accept predicate
  std::atomic<uint64_t> skipped{0};   // not wanted: addressed to another job, worker or request
};

class Subscription {
 public:
  Subscription() = default;
  Subscription(std::unique_ptr<detail::RawReader> raw, std::shared_ptr<SubscriptionStats> stats)
      : raw_(std::move(raw)), stats_(std::move(stats)) {}

  const SubscriptionStats& stats() const { return *stats_; }
  // Samples refused (invalid or rejected); 0 for an empty Subscription.
  uint64_t dropped() const { return stats_ ? stats_->invalid.load() + stats_->rejected.load() : 0; }
  int matched_writers() const { return raw_ ? raw_->matched_writers() : 0; }
  bool wait_for_writers(int n, std::chrono::milliseconds timeout) const;
  explicit operator bool() const { return raw_ != nullptr; }

 private:
  std::unique_ptr<detail::RawReader> raw_;
  std::shared_ptr<SubscriptionStats> stats_;
};

template <class T>
struct SubscribeOptions {
  // Which samples are for this subscriber at all (another job's, worker's or request's are not):
  // false skips the sample quietly (counted in `skipped`, not logged, not an error). Checked after
  // validate() and before accept.
  std::function<bool(const T&)> want;
  // Application-level check after validate(): e.g. "stale policy". Returns a reason to reject.
  std::function<Invalid(const T&)> accept;
  // Overrides the topic's registered profile (tests and benchmarks only).
  std::optional<QosSpec> qos;
};

class Bus {
 public:
  static Result<std::unique_ptr<Bus>> open(const BusOptions& options);
  ~Bus();
  Bus(const Bus&) = delete;
  Bus& operator=(const Bus&) = delete;

  Vendor vendor() const { return backend_->vendor(); }
  const BusOptions& options() const { return options_; }
  std::string participant_guid() const { return backend_->participant_guid(); }

  // A writer on a registered pianola topic (common/dds/topics.h), with that topic's QoS profile.
  template <class T>
  Result<Publisher<T>> publisher(std::string_view topic, std::optional<QosSpec> qos = std::nullopt) {
    auto spec = resolve(topic, TypeTraits<T>::kId, qos);
    if (!spec.ok()) return spec.status();
    auto raw = backend_->create_writer(TypeTraits<T>::kId, std::string(topic), writer_qos(*spec));
    if (!raw.ok()) return raw.status();
    return Publisher<T>(std::move(raw).value());
  }

  // Subscribes `on_sample` to a registered pianola topic.
  template <class T>
  Result<Subscription> subscribe(std::string_view topic, std::function<void(const T&)> on_sample,
                                 SubscribeOptions<T> options = {}) {
    auto spec = resolve(topic, TypeTraits<T>::kId, options.qos);
    if (!spec.ok()) return spec.status();
    auto stats = std::make_shared<SubscriptionStats>();
    auto limiter = std::make_shared<LogRateLimiter>();
    std::string topic_name(topic);
    detail::RawSampleFn raw_fn = [stats, on_sample = std::move(on_sample), want = std::move(options.want),
                                  accept = std::move(options.accept)](const void* p) -> Invalid {
      const T& sample = *static_cast<const T*>(p);
      if (is_stream_probe(sample)) return std::nullopt;
      if (auto why = validate(sample)) {
        stats->invalid.fetch_add(1, std::memory_order_relaxed);
        return why;
      }
      if (want && !want(sample)) {
        stats->skipped.fetch_add(1, std::memory_order_relaxed);
        return std::nullopt;
      }
      if (accept) {
        if (auto why = accept(sample)) {
          stats->rejected.fetch_add(1, std::memory_order_relaxed);
          return why;
        }
      }
      stats->delivered.fetch_add(1, std::memory_order_relaxed);
      on_sample(sample);
      return std::nullopt;
    };
    detail::RejectFn reject_fn = [limiter, topic_name](const std::string& why, const std::string& writer) {
      limiter->log(LogLevel::kWarn, "bus", "dropped a sample on " + topic_name + " from writer " + writer + ": " + why);
    };
    auto raw = backend_->create_reader(TypeTraits<T>::kId, topic_name, *spec, std::move(raw_fn), std::move(reject_fn));
    if (!raw.ok()) return raw.status();
    return Subscription(std::move(raw).value(), std::move(stats));
  }

  // Endpoints seen by discovery so far (all topics, including non-pianola ones).
  std::vector<EndpointInfo> discovered_endpoints() { return backend_->discovered_endpoints(); }

 private:
  Bus(BusOptions options, std::unique_ptr<detail::Backend> backend)
      : options_(std::move(options)), backend_(std::move(backend)) {}
  Result<QosSpec> resolve(std::string_view topic, TypeId type, const std::optional<QosSpec>& qos) const;
  Result<QosSpec> resolve_unchecked(std::string_view topic, TypeId type, const std::optional<QosSpec>& qos) const;
  static Result<QosSpec> checked(std::string_view topic, Result<QosSpec> spec);

  BusOptions options_;
  std::unique_ptr<detail::Backend> backend_;
};

// Implementation of the waits: the vendors signal match changes through listeners, but a bounded
// wait on a count is all callers need (start-up handshakes, tests).
bool wait_until(const std::function<bool()>& done, std::chrono::milliseconds timeout);

template <class T>
bool Publisher<T>::wait_for_readers(int n, std::chrono::milliseconds timeout) const {
  return wait_until([&] { return matched_readers() >= n; }, timeout);
}

}  // namespace pianola
