// Every IDL type round-trips through each vendor and across vendors: a seeded random sample of each
// type is written by one participant and must arrive equal (operator==, field by field) at another.
#include <gtest/gtest.h>

#include <condition_variable>
#include <mutex>
#include <tuple>

#include "tests/common/sample_factory.h"
#include "tests/common/test_bus.h"

namespace pianola {
namespace {

using testing::open_bus;
using testing::private_topic;
using testing::SampleFactory;

constexpr int kSamplesPerType = 3;

QosSpec roundtrip_qos() {
  QosSpec q;
  q.reliable = true;
  q.transient_local = true;  // nothing is lost to the race between match and first write
  q.depth = kSamplesPerType;
  q.max_instances = 64;
  q.max_samples = 64 * kSamplesPerType;
  q.max_samples_per_instance = kSamplesPerType;
  q.max_blocking_s = 5;
  return q;
}

// Collects what one reader received.
template <class T>
struct Inbox {
  std::mutex mu;
  std::condition_variable cv;
  std::vector<T> got;
  bool wait_for(size_t n, std::chrono::seconds timeout) {
    std::unique_lock lock(mu);
    return cv.wait_for(lock, timeout, [&] { return got.size() >= n; });
  }
};

// One type's writer, reader and expected samples.
struct Exchange {
  virtual ~Exchange() = default;
  virtual bool matched() const = 0;
  virtual void send() = 0;
  virtual void check() = 0;
};

template <class T>
struct TypedExchange final : Exchange {
  Publisher<T> pub;
  Subscription sub;
  std::shared_ptr<Inbox<T>> inbox = std::make_shared<Inbox<T>>();
  std::vector<T> sent;

  TypedExchange(Bus& writer_bus, Bus& reader_bus, SampleFactory& factory) {
    const std::string topic = private_topic(TypeTraits<T>::kName);
    SubscribeOptions<T> so;
    so.qos = roundtrip_qos();
    auto box = inbox;
    auto s = reader_bus.subscribe<T>(
        topic,
        [box](const T& v) {
          std::lock_guard lock(box->mu);
          box->got.push_back(v);
          box->cv.notify_all();
        },
        so);
    EXPECT_TRUE(s.ok()) << s.status().message();
    if (s.ok()) sub = std::move(s).value();
    auto p = writer_bus.publisher<T>(topic, roundtrip_qos());
    EXPECT_TRUE(p.ok()) << p.status().message();
    if (p.ok()) pub = std::move(p).value();
    for (int i = 0; i < kSamplesPerType; ++i) sent.push_back(factory.make<T>());
  }
  bool matched() const override { return pub.matched_readers() >= 1 && sub.matched_writers() >= 1; }
  void send() override {
    for (const auto& v : sent) {
      Status st = pub.write(v);
      EXPECT_TRUE(st.ok()) << TypeTraits<T>::kName << ": " << st.message();
    }
  }
  void check() override {
    ASSERT_TRUE(inbox->wait_for(sent.size(), std::chrono::seconds(20)))
        << TypeTraits<T>::kName << ": got " << inbox->got.size() << " of " << sent.size();
    std::lock_guard lock(inbox->mu);
    ASSERT_EQ(inbox->got.size(), sent.size()) << TypeTraits<T>::kName;
    for (size_t i = 0; i < sent.size(); ++i)
      EXPECT_TRUE(inbox->got[i] == sent[i]) << TypeTraits<T>::kName << " sample " << i << " differs";
    EXPECT_EQ(sub.dropped(), 0u) << TypeTraits<T>::kName;
  }
};

class RoundTrip : public ::testing::TestWithParam<std::tuple<Vendor, Vendor>> {};

TEST_P(RoundTrip, EveryTypeArrivesEqual) {
  const auto [wv, rv] = GetParam();
  auto writer_bus = open_bus(wv, "writer");
  auto reader_bus = open_bus(rv, "reader");
  ASSERT_TRUE(writer_bus && reader_bus);
  SampleFactory factory(20261213);
  std::vector<std::unique_ptr<Exchange>> exchanges;
#define PIANOLA_MAKE_EXCHANGE(T) exchanges.push_back(std::make_unique<TypedExchange<T>>(*writer_bus, *reader_bus, factory));
  PIANOLA_MESSAGE_TYPES(PIANOLA_MAKE_EXCHANGE)
#undef PIANOLA_MAKE_EXCHANGE
  ASSERT_EQ(exchanges.size(), static_cast<size_t>(TypeId::kCount));
  ASSERT_TRUE(wait_until(
      [&] {
        for (const auto& e : exchanges)
          if (!e->matched()) return false;
        return true;
      },
      std::chrono::seconds(30)))
      << "not every writer/reader pair matched";
  for (auto& e : exchanges) e->send();
  for (auto& e : exchanges) e->check();
}

INSTANTIATE_TEST_SUITE_P(
    Vendors, RoundTrip,
    ::testing::Values(std::make_tuple(Vendor::kCyclone, Vendor::kCyclone),
                      std::make_tuple(Vendor::kFastDds, Vendor::kFastDds),
                      std::make_tuple(Vendor::kCyclone, Vendor::kFastDds),
                      std::make_tuple(Vendor::kFastDds, Vendor::kCyclone)),
    [](const auto& p) {
      return std::string(testing::vendor_label(std::get<0>(p.param))) + "To" +
             testing::vendor_label(std::get<1>(p.param));
    });

}  // namespace
}  // namespace pianola
