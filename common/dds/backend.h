// The vendor boundary of the bus (internal to common/). Each backend maps plain message types to its
// generated wire types, QosSpec to vendor QoS, and vendor return codes to Status. Nothing above this
// interface sees a vendor type.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/dds/bus_options.h"
#include "common/dds/qos.h"
#include "common/messages.h"
#include "common/status.h"

namespace pianola {

// A discovered remote (or local) endpoint.
struct EndpointInfo {
  std::string topic;
  std::string type;
  bool is_writer = false;
  std::string guid;         // endpoint GUID, hex
  std::string participant;  // participant GUID prefix, hex
};

namespace detail {

// Called on a vendor thread for each received sample, with a pointer to the decoded plain message of
// the reader's TypeId. Returns a reason when the sample was rejected (then the backend names the
// writer to `on_reject`).
using RawSampleFn = std::function<std::optional<std::string>(const void* plain)>;
using RejectFn = std::function<void(const std::string& reason, const std::string& writer)>;

class RawWriter {
 public:
  virtual ~RawWriter() = default;
  // Writes one sample; it has been handed to the transport when this returns.
  virtual Status write(const void* plain) = 0;
  virtual int matched_readers() const = 0;
  // Waits until every matched reliable reader has acknowledged everything written; false on timeout.
  virtual bool wait_for_acks(double timeout_s) = 0;
};

class RawReader {
 public:
  virtual ~RawReader() = default;
  virtual int matched_writers() const = 0;
};

class Backend {
 public:
  virtual ~Backend() = default;
  virtual Vendor vendor() const = 0;
  virtual Result<std::unique_ptr<RawWriter>> create_writer(TypeId type, const std::string& topic,
                                                           const QosSpec& qos) = 0;
  virtual Result<std::unique_ptr<RawReader>> create_reader(TypeId type, const std::string& topic, const QosSpec& qos,
                                                           RawSampleFn on_sample, RejectFn on_reject) = 0;
  virtual std::vector<EndpointInfo> discovered_endpoints() = 0;
  virtual std::string participant_guid() const = 0;
};

// A decode target reused from sample to sample on this thread, so that its vectors keep their
// capacity (a 32-step TransitionBatch has 96 float vectors). A decode nested in a callback on the
// same thread (a local delivery of the same type, made while handling a sample) gets a fresh one.
template <class T>
class ReusedSample {
 public:
  ReusedSample() : nested_(busy()) { busy() = true; }
  ~ReusedSample() {
    if (!nested_) busy() = false;
  }
  ReusedSample(const ReusedSample&) = delete;
  ReusedSample& operator=(const ReusedSample&) = delete;
  T& get() { return nested_ ? fresh_ : reused(); }

 private:
  static bool& busy() {
    thread_local bool b = false;
    return b;
  }
  static T& reused() {
    thread_local T t;
    return t;
  }
  const bool nested_;
  T fresh_{};
};

Result<std::unique_ptr<Backend>> make_cyclone_backend(const BusOptions& options);
Result<std::unique_ptr<Backend>> make_fastdds_backend(const BusOptions& options);

// CDR-serialized size of a plain message (both vendors use the same XCDR1 encoding for @final types).
size_t serialized_size(TypeId type, const void* plain);

}  // namespace detail
}  // namespace pianola
