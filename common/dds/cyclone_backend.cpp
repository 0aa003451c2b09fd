// Cyclone DDS (C API) backend of the bus.
#include <array>
#include <atomic>
#include <cstdio>
#include <mutex>
#include <string>

#include <dds/dds.h>

#include "common/dds/backend.h"
#include "common/dds/cyclone_codec.h"
#include "common/dds/dds_config.h"

namespace pianola::detail {
namespace {

Status dds_error(const char* what, dds_return_t rc) {
  return internal_error(std::string("Cyclone DDS ") + what + " failed: " + dds_strretcode(rc));
}

std::string hex_guid(const dds_guid_t& g) {
  std::string out;
  char buf[3];
  for (unsigned char b : g.v) {
    std::snprintf(buf, sizeof buf, "%02x", b);
    out += buf;
  }
  return out;
}

// Owns a dds_qos_t.
struct Qos {
  dds_qos_t* q = dds_create_qos();
  ~Qos() { dds_delete_qos(q); }
  Qos() = default;
  Qos(const Qos&) = delete;
  Qos& operator=(const Qos&) = delete;
};

void apply(const QosSpec& s, dds_qos_t* q) {
  dds_qset_reliability(q, s.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT,
                       static_cast<dds_duration_t>(s.max_blocking_s * 1e9));
  dds_qset_durability(q, s.transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, s.keep_all ? DDS_HISTORY_KEEP_ALL : DDS_HISTORY_KEEP_LAST, s.keep_all ? 1 : s.depth);
  dds_qset_resource_limits(q, s.max_samples, s.max_instances, s.max_samples_per_instance);
}

// Per-type operations, instantiated for every message type.
struct TypeOps {
  const dds_topic_descriptor_t* descriptor;
  Status (*write)(dds_entity_t writer, const void* plain);
  // Takes everything available, decoding each sample into a plain message for `fn`.
  void (*drain)(dds_entity_t reader, const RawSampleFn& fn, const RejectFn& reject);
};

std::string writer_name(dds_entity_t reader, dds_instance_handle_t publication) {
  dds_builtintopic_endpoint_t* ep = dds_get_matched_publication_data(reader, publication);
  if (ep == nullptr) return "(unknown writer)";
  std::string name = hex_guid(ep->key);
  dds_builtintopic_free_endpoint(ep);
  return name;
}

// With Internal/WriteBatch on (deploy/'s configs), dds_write only queues the sample in the writer's
// message and dds_write_flush sends it; without it dds_write sends and the flush is a no-op.
template <class T>
Status write_impl(dds_entity_t writer, const void* plain) {
  using W = typename cyclone::Wire<T>::type;
  W w{};
  cyclone::Arena arena;
  cyclone::to_wire(*static_cast<const T*>(plain), w, arena);
  const dds_return_t rc = dds_write(writer, &w);
  dds_write_flush(writer);
  if (rc == DDS_RETCODE_TIMEOUT)
    return timeout_error("write blocked past max_blocking_time: the readers are not keeping up");
  if (rc < 0) return dds_error("dds_write", rc);
  return Status::success();
}

template <class T>
void drain_impl(dds_entity_t reader, const RawSampleFn& fn, const RejectFn& reject) {
  constexpr int kBatch = 64;
  void* samples[kBatch];
  dds_sample_info_t infos[kBatch];
  ReusedSample<T> reused;
  T& plain = reused.get();
  for (;;) {
    samples[0] = nullptr;
    const dds_return_t n = dds_take(reader, samples, infos, kBatch, kBatch);
    if (n <= 0) return;
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      cyclone::from_wire(*static_cast<const typename cyclone::Wire<T>::type*>(samples[i]), plain);
      if (auto why = fn(&plain)) reject(*why, writer_name(reader, infos[i].publication_handle));
    }
    dds_return_loan(reader, samples, n);
    if (n < kBatch) return;
  }
}

const std::array<TypeOps, static_cast<size_t>(TypeId::kCount)> kOps = {{
#define PIANOLA_OPS(T) TypeOps{cyclone::Wire<T>::descriptor(), &write_impl<T>, &drain_impl<T>},
    PIANOLA_MESSAGE_TYPES(PIANOLA_OPS)
#undef PIANOLA_OPS
}};

class CycloneWriter final : public RawWriter {
 public:
  CycloneWriter(dds_entity_t writer, const TypeOps& ops) : writer_(writer), ops_(ops) {}
  ~CycloneWriter() override { dds_delete(writer_); }
  Status write(const void* plain) override { return ops_.write(writer_, plain); }
  bool wait_for_acks(double timeout_s) override {
    return dds_wait_for_acks(writer_, static_cast<dds_duration_t>(timeout_s * 1e9)) == DDS_RETCODE_OK;
  }
  int matched_readers() const override {
    dds_publication_matched_status_t st{};
    if (dds_get_publication_matched_status(writer_, &st) < 0) return 0;
    return static_cast<int>(st.current_count);
  }

 private:
  dds_entity_t writer_;
  const TypeOps& ops_;
};

class CycloneReader final : public RawReader {
 public:
  CycloneReader(const TypeOps& ops, RawSampleFn fn, RejectFn reject)
      : ops_(ops), fn_(std::move(fn)), reject_(std::move(reject)) {}
  ~CycloneReader() override {
    if (reader_ > 0) dds_delete(reader_);  // waits for a running listener callback to return
  }
  Status open(dds_entity_t participant, dds_entity_t topic, const dds_qos_t* qos) {
    dds_listener_t* l = dds_create_listener(this);
    dds_lset_data_available(l, &CycloneReader::on_data);
    reader_ = dds_create_reader(participant, topic, qos, l);
    dds_delete_listener(l);
    if (reader_ < 0) return dds_error("dds_create_reader", reader_);
    // Samples that arrived before the listener was attached (transient-local history).
    ops_.drain(reader_, fn_, reject_);
    return Status::success();
  }
  int matched_writers() const override {
    dds_subscription_matched_status_t st{};
    if (dds_get_subscription_matched_status(reader_, &st) < 0) return 0;
    return static_cast<int>(st.current_count);
  }

 private:
  static void on_data(dds_entity_t reader, void* arg) {
    auto* self = static_cast<CycloneReader*>(arg);
    self->ops_.drain(reader, self->fn_, self->reject_);
  }

  const TypeOps& ops_;
  RawSampleFn fn_;
  RejectFn reject_;
  dds_entity_t reader_ = 0;
};

class CycloneBackend final : public Backend {
 public:
  ~CycloneBackend() override {
    if (participant_ > 0) dds_delete(participant_);
    if (domain_ > 0) dds_delete(domain_);
  }

  Status open(const BusOptions& o) {
    std::string config;
    if (o.config_file.empty()) {
      config = cyclone_loopback_config(o.max_participants_per_host);
    } else {
      config = "file://" + o.config_file;
    }
    // A second bus on the same domain in this process shares the first one's domain and config.
    const dds_entity_t d = dds_create_domain(o.domain, config.c_str());
    if (d > 0) {
      domain_ = d;
    } else if (d != DDS_RETCODE_PRECONDITION_NOT_MET) {
      return dds_error("dds_create_domain", d)
          .with_context(o.config_file.empty() ? std::string("embedded loopback config") : "config " + o.config_file);
    }
    Qos pq;
    dds_qset_entity_name(pq.q, o.participant_name.c_str());
    participant_ = dds_create_participant(o.domain, pq.q, nullptr);
    if (participant_ < 0) return dds_error("dds_create_participant", participant_);
    return Status::success();
  }

  Vendor vendor() const override { return Vendor::kCyclone; }

  Result<std::unique_ptr<RawWriter>> create_writer(TypeId type, const std::string& topic, const QosSpec& qos) override {
    const TypeOps& ops = kOps[static_cast<size_t>(type)];
    auto t = make_topic(ops, topic);
    if (!t.ok()) return t.status();
    Qos q;
    apply(qos, q.q);
    const dds_entity_t w = dds_create_writer(participant_, *t, q.q, nullptr);
    if (w < 0) return dds_error("dds_create_writer", w).with_context(topic);
    return std::unique_ptr<RawWriter>(std::make_unique<CycloneWriter>(w, ops));
  }

  Result<std::unique_ptr<RawReader>> create_reader(TypeId type, const std::string& topic, const QosSpec& qos,
                                                   RawSampleFn fn, RejectFn reject) override {
    const TypeOps& ops = kOps[static_cast<size_t>(type)];
    auto t = make_topic(ops, topic);
    if (!t.ok()) return t.status();
    Qos q;
    apply(qos, q.q);
    auto r = std::make_unique<CycloneReader>(ops, std::move(fn), std::move(reject));
    if (Status st = r->open(participant_, *t, q.q); !st.ok()) return st.with_context(topic);
    return std::unique_ptr<RawReader>(std::move(r));
  }

  std::vector<EndpointInfo> discovered_endpoints() override {
    std::lock_guard lock(mu_);
    if (builtin_pub_ == 0) {
      builtin_pub_ = dds_create_reader(participant_, DDS_BUILTIN_TOPIC_DCPSPUBLICATION, nullptr, nullptr);
      builtin_sub_ = dds_create_reader(participant_, DDS_BUILTIN_TOPIC_DCPSSUBSCRIPTION, nullptr, nullptr);
    }
    std::vector<EndpointInfo> out;
    read_builtin(builtin_pub_, true, out);
    read_builtin(builtin_sub_, false, out);
    return out;
  }

  std::string participant_guid() const override {
    dds_guid_t g;
    if (dds_get_guid(participant_, &g) < 0) return "";
    return hex_guid(g);
  }

 private:
  Result<dds_entity_t> make_topic(const TypeOps& ops, const std::string& name) {
    const dds_entity_t t = dds_create_topic(participant_, ops.descriptor, name.c_str(), nullptr, nullptr);
    if (t < 0) return dds_error("dds_create_topic", t).with_context(name);
    return t;
  }

  static void read_builtin(dds_entity_t reader, bool is_writer, std::vector<EndpointInfo>& out) {
    if (reader <= 0) return;
    constexpr int kMax = 256;
    void* samples[kMax];
    dds_sample_info_t infos[kMax];
    samples[0] = nullptr;
    const dds_return_t n = dds_read_mask(reader, samples, infos, kMax, kMax, DDS_ALIVE_INSTANCE_STATE);
    for (int i = 0; i < n; ++i) {
      if (!infos[i].valid_data) continue;
      const auto* ep = static_cast<const dds_builtintopic_endpoint_t*>(samples[i]);
      if (ep->topic_name == nullptr || std::string(ep->topic_name).rfind("DCPS", 0) == 0) continue;
      out.push_back({ep->topic_name, ep->type_name ? ep->type_name : "", is_writer, hex_guid(ep->key),
                     hex_guid(ep->participant_key)});
    }
    if (n > 0) dds_return_loan(reader, samples, n);
  }

  dds_entity_t domain_ = 0;
  dds_entity_t participant_ = 0;
  std::mutex mu_;
  dds_entity_t builtin_pub_ = 0;
  dds_entity_t builtin_sub_ = 0;
};

}  // namespace

Result<std::unique_ptr<Backend>> make_cyclone_backend(const BusOptions& options) {
  auto b = std::make_unique<CycloneBackend>();
  if (Status st = b->open(options); !st.ok()) return st;
  return std::unique_ptr<Backend>(std::move(b));
}

}  // namespace pianola::detail
