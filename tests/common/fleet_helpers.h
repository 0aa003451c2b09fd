// Helpers for tests that run pianola processes on the test's DDS domain (PIANOLA_BINARY,
// PIANOLA_TEST_DOMAIN come from tests/CMakeLists.txt).
#pragma once

#include <cstdio>
#include <filesystem>
#include <string>
#include <unistd.h>
#include <vector>

#include <gtest/gtest.h>

#include "common/process.h"

namespace pianola::testing {

// A small, fast DroQ so that tests train within seconds; with the built-in one-note song (24-step
// episodes) episodes turn over quickly.
inline const char* kSmallDroq = "droq.hidden=32,droq.layers=2,droq.batch_size=32,droq.warmup_steps=200";

inline std::vector<std::string> dds_flags() {
  return {"--dds", "cyclone", "--domain", std::to_string(PIANOLA_TEST_DOMAIN)};
}

// A fresh directory named after the running test, `what` and this process.
inline std::string temp_dir(const std::string& what) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::filesystem::path p = std::filesystem::temp_directory_path() /
                            ("pianola-" + std::string(info->name()) + "-" + what + "-" + std::to_string(getpid()));
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p.string();
}

// `pianola ARGS --dds cyclone --domain <test domain>`; stdout captured or not; stderr (and stdout
// when not captured) appended to `log` when given.
inline ChildProcess spawn_pianola(std::vector<std::string> args, bool capture = false, const std::string& log = "") {
  std::vector<std::string> argv = {PIANOLA_BINARY};
  argv.insert(argv.end(), args.begin(), args.end());
  const auto d = dds_flags();
  argv.insert(argv.end(), d.begin(), d.end());
  auto c = ChildProcess::spawn(argv, {{}, capture, log});
  EXPECT_TRUE(c.ok()) << c.status().message();
  return std::move(c).value();
}

// The whole file, or "" if it cannot be read.
inline std::string read_text(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return "";
  std::string s;
  char buf[4096];
  for (size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) s.append(buf, n);
  std::fclose(f);
  return s;
}

}  // namespace pianola::testing
