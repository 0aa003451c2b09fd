// Helpers for tests that use real DDS on loopback.
#pragma once

#include <string>
#include <unistd.h>

#include <gtest/gtest.h>

#include "common/dds/bus.h"

namespace pianola::testing {

inline BusOptions test_bus_options(Vendor v, const std::string& name) {
  BusOptions o;
  o.vendor = v;
  o.domain = PIANOLA_TEST_DOMAIN;
  o.participant_name = name;
  return o;
}

inline std::unique_ptr<Bus> open_bus(Vendor v, const std::string& name = "test") {
  auto bus = Bus::open(test_bus_options(v, name));
  EXPECT_TRUE(bus.ok()) << bus.status().message();
  return bus.ok() ? std::move(bus).value() : nullptr;
}

// A topic name private to this test and process, so parallel tests never share data.
inline std::string private_topic(const std::string& what) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return "test/" + std::string(info->test_suite_name()) + "/" + info->name() + "/" + what + "/" +
         std::to_string(::getpid());
}

inline const char* vendor_label(Vendor v) { return v == Vendor::kCyclone ? "Cyclone" : "FastDds"; }

}  // namespace pianola::testing
