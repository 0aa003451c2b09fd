// Fast DDS 2.9 (C++ API) backend of the bus.
#include <array>
#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <sstream>
#include <type_traits>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include "common/dds/backend.h"
#include "common/dds/dds_config.h"
#include "common/dds/fastdds_codec.h"
#include "common/log.h"

namespace pianola::detail {
namespace {

namespace fd = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;

std::string to_string(const rtps::GUID_t& guid) {
  std::ostringstream s;
  s << guid;
  return s.str();
}
std::string to_string(const rtps::GuidPrefix_t& prefix) {
  std::ostringstream s;
  s << prefix;
  return s.str();
}

int32_t limit(int32_t v) { return v > 0 ? v : 0; }  // Fast DDS: 0 = unlimited

template <class Q>
void apply_common(const QosSpec& s, Q& q) {
  q.reliability().kind = s.reliable ? fd::RELIABLE_RELIABILITY_QOS : fd::BEST_EFFORT_RELIABILITY_QOS;
  q.reliability().max_blocking_time = eprosima::fastrtps::Duration_t(s.max_blocking_s);
  q.durability().kind = s.transient_local ? fd::TRANSIENT_LOCAL_DURABILITY_QOS : fd::VOLATILE_DURABILITY_QOS;
  q.history().kind = s.keep_all ? fd::KEEP_ALL_HISTORY_QOS : fd::KEEP_LAST_HISTORY_QOS;
  q.history().depth = s.keep_all ? 1 : s.depth;
  q.resource_limits().max_samples = limit(s.max_samples);
  q.resource_limits().max_instances = limit(s.max_instances);
  q.resource_limits().max_samples_per_instance = limit(s.max_samples_per_instance);
  q.resource_limits().allocated_samples = s.max_samples > 0 ? std::min(100, s.max_samples) : 100;
  // A writer's list of changes per matched reader grows by one element per write past
  // allocated_samples, copying the whole list each time: a keep-all window of a few thousand
  // unacknowledged samples then costs more than sending them. A bounded writer window
  // (writer_max_samples) is allocated whole.
  if constexpr (std::is_same_v<Q, fd::DataWriterQos>)
    if (s.writer_max_samples > 0 && s.max_samples > 0) q.resource_limits().allocated_samples = s.max_samples;
  q.endpoint().history_memory_policy = rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
}

struct TypeOps {
  fd::TopicDataType* (*make_type)();
  ReturnCode_t (*write)(fd::DataWriter* writer, const void* plain);
  void (*drain)(fd::DataReader* reader, const RawSampleFn& fn, const RejectFn& reject);
  size_t (*size)(const void* plain);
  const void* (*probe)();  // the type's stream-start probe (validate.h), or nullptr
};

template <class T>
ReturnCode_t write_impl(fd::DataWriter* writer, const void* plain) {
  thread_local typename fastdds::Wire<T>::type w;  // reused: its vectors keep their capacity
  fastdds::to_wire(*static_cast<const T*>(plain), w);
  return writer->write(&w, fd::HANDLE_NIL);
}

template <class T>
void drain_impl(fd::DataReader* reader, const RawSampleFn& fn, const RejectFn& reject) {
  ReusedSample<typename fastdds::Wire<T>::type> reused_wire;
  ReusedSample<T> reused_plain;
  auto& w = reused_wire.get();
  T& plain = reused_plain.get();
  fd::SampleInfo info;
  while (reader->take_next_sample(&w, &info) == ReturnCode_t::RETCODE_OK) {
    if (!info.valid_data) continue;
    fastdds::from_wire(w, plain);
    if (auto why = fn(&plain)) reject(*why, to_string(info.sample_identity.writer_guid()));
  }
}

template <class T>
size_t size_impl(const void* plain) {
  typename fastdds::Wire<T>::type w;
  fastdds::to_wire(*static_cast<const T*>(plain), w);
  typename fastdds::Wire<T>::pubsub ps;
  return ps.getSerializedSizeProvider(&w)();
}

template <class T>
const void* probe_impl() {
  if constexpr (std::is_same_v<T, TransitionBatch>) {
    static const TransitionBatch probe{};
    return &probe;
  } else {
    return nullptr;
  }
}

template <class T>
fd::TopicDataType* make_type_impl() {
  return new typename fastdds::Wire<T>::pubsub();  // owned by the TypeSupport it is handed to
}

const std::array<TypeOps, static_cast<size_t>(TypeId::kCount)> kOps = {{
#define PIANOLA_OPS(T) TypeOps{&make_type_impl<T>, &write_impl<T>, &drain_impl<T>, &size_impl<T>, &probe_impl<T>},
    PIANOLA_MESSAGE_TYPES(PIANOLA_OPS)
#undef PIANOLA_OPS
}};

// Start-of-stream handshake with newly matched readers. A Cyclone DDS 0.10 reader takes the first
// HEARTBEAT it processes from a non-Cyclone writer as the start of its session: every sequence
// number up to that heartbeat's last one that it has not received by then is treated as old history
// and skipped for good (and acknowledged, so the writer drops it). A Fast DDS writer sends its first
// heartbeat at match time, which the reader ignores if it has not yet discovered the writer, and the
// next one only at its period, which a flat-out synchronous writer delays further; a burst written
// in between loses whatever the reader's socket dropped (hundreds of samples seen under load). So
// after a reader matches, the next write waits until every matched reliable reader has acknowledged
// it: a reader acknowledges only after it has processed a heartbeat, and from then on it repairs
// every gap instead of skipping it. Only volatile keep-all streams (transitions, control) need this;
// transient-local readers catch up on the writer's history instead, and keep-last may drop anyway.
// The confirmed write itself can still be skipped, when the reader had not yet discovered the
// writer as it arrived (about 1 stream start in 10 in bench transport): so on a type with a
// stream-start probe (TransitionBatch) the confirmed write is a probe, which readers drop anyway,
// and the sample follows it.
class FastWriter final : public RawWriter, public fd::DataWriterListener {
 public:
  FastWriter(fd::Publisher* pub, const TypeOps& ops, const QosSpec& qos)
      : pub_(pub),
        ops_(ops),
        keep_all_(qos.keep_all),
        handshake_(qos.reliable && qos.keep_all && !qos.transient_local),
        max_blocking_(qos.max_blocking_s),
        max_blocking_duration_(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
            std::chrono::duration<double>(qos.max_blocking_s))) {}
  ~FastWriter() override {
    if (w_ != nullptr) pub_->delete_datawriter(w_);
  }
  void attach(fd::DataWriter* w) { w_ = w; }
  Status write(const void* plain) override {  // synchronous: each write is sent now
    // Taken before the write: a reader that matches during it is confirmed by the next one.
    const bool confirm = handshake_ && new_reader_.exchange(false, std::memory_order_acq_rel);
    if (const void* probe = confirm ? ops_.probe() : nullptr) {
      if (Status st = write_now(probe); !st.ok()) {
        new_reader_.store(true, std::memory_order_release);
        return st;
      }
      await_new_reader();
      return write_now(plain);
    }
    if (Status st = write_now(plain); !st.ok()) {
      if (confirm) new_reader_.store(true, std::memory_order_release);
      return st;
    }
    if (confirm) await_new_reader();
    return Status::success();
  }
  // Fast DDS 2.9 may end a write blocked on a full keep-all history with RETCODE_TIMEOUT long
  // before max_blocking_time (seen after 10-25 ms): a wake-up on an acknowledgement that freed
  // nothing yet. The sample was not added, so it is written again until max_blocking_time is over.
  Status write_now(const void* plain) {
    const auto deadline = std::chrono::steady_clock::now() + max_blocking_duration_;
    ReturnCode_t rc = ops_.write(w_, plain);
    while (keep_all_ && rc == ReturnCode_t::RETCODE_TIMEOUT && std::chrono::steady_clock::now() < deadline)
      rc = ops_.write(w_, plain);
    if (rc == ReturnCode_t::RETCODE_OK) return Status::success();
    if (keep_all_) return timeout_error("write blocked past max_blocking_time: the readers are not keeping up");
    return internal_error("Fast DDS DataWriter::write failed");
  }
  // The sample is written either way; a reader that does not answer in time is left to the usual
  // back-pressure (a keep-all history fills and blocks), and the write is not reported failed.
  void await_new_reader() {
    if (w_->wait_for_acknowledgments(max_blocking_) != ReturnCode_t::RETCODE_OK)
      log_line(LogLevel::kWarn, "bus", "a newly matched reader did not acknowledge within max_blocking_time");
  }
  bool wait_for_acks(double timeout_s) override {
    return w_->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(timeout_s)) == ReturnCode_t::RETCODE_OK;
  }
  int matched_readers() const override {
    fd::PublicationMatchedStatus st;
    if (w_->get_publication_matched_status(st) != ReturnCode_t::RETCODE_OK) return 0;
    return st.current_count;
  }
  void on_publication_matched(fd::DataWriter*, const fd::PublicationMatchedStatus& info) override {
    if (info.current_count_change > 0) new_reader_.store(true, std::memory_order_release);
  }

 private:
  fd::Publisher* pub_;
  fd::DataWriter* w_ = nullptr;
  const TypeOps& ops_;
  const bool keep_all_;
  const bool handshake_;  // volatile reliable keep-all: confirm newly matched readers
  const eprosima::fastrtps::Duration_t max_blocking_;
  const std::chrono::steady_clock::duration max_blocking_duration_;
  std::atomic<bool> new_reader_{false};
};

class FastReader final : public RawReader, public fd::DataReaderListener {
 public:
  FastReader(fd::Subscriber* sub, const TypeOps& ops, RawSampleFn fn, RejectFn reject)
      : sub_(sub), ops_(ops), fn_(std::move(fn)), reject_(std::move(reject)) {}
  ~FastReader() override {
    if (r_ != nullptr) {
      r_->set_listener(nullptr);
      {
        std::lock_guard lock(mu_);  // waits for a callback in progress; later ones see closing_
        closing_ = true;
      }
      sub_->delete_datareader(r_);
    }
  }
  void attach(fd::DataReader* r) { r_ = r; }
  void on_data_available(fd::DataReader* reader) override {
    std::lock_guard lock(mu_);
    if (!closing_) ops_.drain(reader, fn_, reject_);
  }
  int matched_writers() const override {
    fd::SubscriptionMatchedStatus st;
    if (r_->get_subscription_matched_status(st) != ReturnCode_t::RETCODE_OK) return 0;
    return st.current_count;
  }

 private:
  fd::Subscriber* sub_;
  const TypeOps& ops_;
  RawSampleFn fn_;
  RejectFn reject_;
  fd::DataReader* r_ = nullptr;
  std::mutex mu_;
  bool closing_ = false;
};

class FastBackend final : public Backend, public fd::DomainParticipantListener {
 public:
  ~FastBackend() override {
    if (participant_ != nullptr) {
      participant_->set_listener(nullptr);
      participant_->delete_contained_entities();
      fd::DomainParticipantFactory::get_instance()->delete_participant(participant_);
    }
  }

  Status open(const BusOptions& o) {
    auto* factory = fd::DomainParticipantFactory::get_instance();
    fd::DomainParticipantQos pq;
    if (o.config_file.empty()) {
      const std::string xml = fastdds_loopback_profiles(o.max_participants_per_host);
      // Loading the same profile twice in one process fails harmlessly: the first one stays.
      factory->load_XML_profiles_string(xml.c_str(), xml.size());
      if (factory->get_participant_qos_from_profile(kFastDdsParticipantProfile, pq) != ReturnCode_t::RETCODE_OK)
        return internal_error("the embedded Fast DDS loopback profile did not load");
    } else {
      if (factory->load_XML_profiles_file(o.config_file) != ReturnCode_t::RETCODE_OK)
        return invalid_argument("Fast DDS could not load profiles file " + o.config_file +
                                ": check that it exists and is a Fast DDS 2.9 XML profiles file");
      if (factory->get_participant_qos_from_profile(kFastDdsParticipantProfile, pq) != ReturnCode_t::RETCODE_OK)
        pq = factory->get_default_participant_qos();  // the file's is_default_profile, if any
    }
    pq.name(o.participant_name);
    participant_ = factory->create_participant(o.domain, pq, this, fd::StatusMask::none());
    if (participant_ == nullptr)
      return internal_error("Fast DDS could not create a participant on domain " + std::to_string(o.domain));
    publisher_ = participant_->create_publisher(fd::PUBLISHER_QOS_DEFAULT);
    subscriber_ = participant_->create_subscriber(fd::SUBSCRIBER_QOS_DEFAULT);
    if (publisher_ == nullptr || subscriber_ == nullptr)
      return internal_error("Fast DDS could not create a publisher/subscriber");
    return Status::success();
  }

  Vendor vendor() const override { return Vendor::kFastDds; }

  Result<std::unique_ptr<RawWriter>> create_writer(TypeId type, const std::string& topic, const QosSpec& qos) override {
    const TypeOps& ops = kOps[static_cast<size_t>(type)];
    auto t = make_topic(type, topic);
    if (!t.ok()) return t.status();
    fd::DataWriterQos wq = publisher_->get_default_datawriter_qos();
    apply_common(qos, wq);
    wq.reliable_writer_qos().times.heartbeatPeriod = eprosima::fastrtps::Duration_t(qos.heartbeat_period_s);
    wq.publish_mode().kind = fd::SYNCHRONOUS_PUBLISH_MODE;
    auto writer = std::make_unique<FastWriter>(publisher_, ops, qos);
    fd::DataWriter* w = publisher_->create_datawriter(*t, wq, writer.get(), fd::StatusMask::publication_matched());
    if (w == nullptr) return internal_error("Fast DDS could not create a writer on " + topic + " (inconsistent QoS?)");
    writer->attach(w);
    return std::unique_ptr<RawWriter>(std::move(writer));
  }

  Result<std::unique_ptr<RawReader>> create_reader(TypeId type, const std::string& topic, const QosSpec& qos,
                                                   RawSampleFn fn, RejectFn reject) override {
    const TypeOps& ops = kOps[static_cast<size_t>(type)];
    auto t = make_topic(type, topic);
    if (!t.ok()) return t.status();
    fd::DataReaderQos rq = subscriber_->get_default_datareader_qos();
    apply_common(qos, rq);
    // Acknowledge a heartbeat at once (default: 5 ms later). A writer whose window of unacknowledged
    // data is full (a Cyclone writer at its WhcHigh, a Fast DDS one at writer_max_samples) waits for
    // this answer; with the delay a Cyclone -> Fast DDS stream of 50 KB batches ran at a fifth of
    // the reverse direction.
    rq.reliable_reader_qos().times.heartbeatResponseDelay = eprosima::fastrtps::Duration_t(0, 0);
    auto r = std::make_unique<FastReader>(subscriber_, ops, std::move(fn), std::move(reject));
    fd::DataReader* dr = subscriber_->create_datareader(*t, rq, r.get(), fd::StatusMask::data_available());
    if (dr == nullptr) return internal_error("Fast DDS could not create a reader on " + topic + " (inconsistent QoS?)");
    r->attach(dr);
    return std::unique_ptr<RawReader>(std::move(r));
  }

  std::vector<EndpointInfo> discovered_endpoints() override {
    std::lock_guard lock(mu_);
    std::vector<EndpointInfo> out;
    for (const auto& [guid, ep] : endpoints_) out.push_back(ep);
    return out;
  }

  std::string participant_guid() const override { return to_string(participant_->guid()); }

  // DomainParticipantListener: discovery of remote endpoints, for `pianola topic list`.
  void on_publisher_discovery(fd::DomainParticipant*, rtps::WriterDiscoveryInfo&& info) override {
    record(info.status == rtps::WriterDiscoveryInfo::DISCOVERED_WRITER ||
               info.status == rtps::WriterDiscoveryInfo::CHANGED_QOS_WRITER,
           info.info.topicName().to_string(), info.info.typeName().to_string(), true, info.info.guid());
  }
  void on_subscriber_discovery(fd::DomainParticipant*, rtps::ReaderDiscoveryInfo&& info) override {
    record(info.status == rtps::ReaderDiscoveryInfo::DISCOVERED_READER ||
               info.status == rtps::ReaderDiscoveryInfo::CHANGED_QOS_READER,
           info.info.topicName().to_string(), info.info.typeName().to_string(), false, info.info.guid());
  }

 private:
  void record(bool alive, std::string topic, std::string type, bool is_writer, const rtps::GUID_t& guid) {
    std::lock_guard lock(mu_);
    const std::string key = to_string(guid);
    if (!alive) {
      endpoints_.erase(key);
      return;
    }
    endpoints_[key] = EndpointInfo{std::move(topic), std::move(type), is_writer, key, to_string(guid.guidPrefix)};
  }

  Result<fd::Topic*> make_topic(TypeId type, const std::string& name) {
    std::lock_guard lock(mu_);
    if (auto it = topics_.find(name); it != topics_.end()) return it->second;
    const std::string tname = wire_type_name(type);
    if (participant_->find_type(tname).empty()) {
      fd::TypeSupport ts(kOps[static_cast<size_t>(type)].make_type());
      if (ts.register_type(participant_) != ReturnCode_t::RETCODE_OK)
        return internal_error("Fast DDS could not register type " + tname);
    }
    fd::Topic* t = participant_->create_topic(name, tname, fd::TOPIC_QOS_DEFAULT);
    if (t == nullptr) return internal_error("Fast DDS could not create topic " + name + " of type " + tname);
    topics_[name] = t;
    return t;
  }

  fd::DomainParticipant* participant_ = nullptr;
  fd::Publisher* publisher_ = nullptr;
  fd::Subscriber* subscriber_ = nullptr;
  std::mutex mu_;
  std::map<std::string, fd::Topic*> topics_;
  std::map<std::string, EndpointInfo> endpoints_;
};

}  // namespace

Result<std::unique_ptr<Backend>> make_fastdds_backend(const BusOptions& options) {
  auto b = std::make_unique<FastBackend>();
  if (Status st = b->open(options); !st.ok()) return st;
  return std::unique_ptr<Backend>(std::move(b));
}

size_t serialized_size(TypeId type, const void* plain) { return kOps[static_cast<size_t>(type)].size(plain); }

}  // namespace pianola::detail
