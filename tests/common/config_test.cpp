// common/config.h: every rejection rule of the typed field tables, the canonical formatting, the
// prefix registry and the single-key getters.
#include "common/config.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>

#include <gtest/gtest.h>

namespace pianola::config {
namespace {

struct Demo {
  enum class Mode { kFast, kSlow };
  bool on = true;
  int count = 4;
  int64_t big = 7;
  uint64_t seed = 1;
  double coef = 0.5;
  double offset = -1;
  double wild = 0;
  double precise = 0.1;
  std::string name = "x";
  std::string flavour = "a";
  Mode mode = Mode::kFast;
};

const Table<Demo>& demo_table() {
  static const Table<Demo> kTable(
      {"demo.", "extra."},
      {
          bool_field<Demo>("demo.on", &Demo::on),
          int_field<Demo>("demo.count", &Demo::count, 1, 100),
          int_field<Demo>("demo.big", &Demo::big, -5, 1000000000000),
          uint_field<Demo>("demo.seed", &Demo::seed, 0, 1000),
          double_field<Demo>("demo.coef", &Demo::coef, half_open(0, 1)),
          double_field<Demo>("demo.offset", &Demo::offset, finite()),
          double_field<Demo>("demo.wild", &Demo::wild,
                             Range{-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                                   false, false, true}),
          double_field<Demo>("extra.precise", &Demo::precise, above(0), DoubleFormat::kSignificant17),
          string_field<Demo>(
              "demo.name", [](auto& d) -> auto& { return d.name; }),  // any callable
          string_field<Demo>("demo.flavour", &Demo::flavour, {"a", "b"}),
          enum_field<Demo>("demo.mode", &Demo::mode,
                           std::vector<std::pair<std::string, Demo::Mode>>{{"fast", Demo::Mode::kFast},
                                                                           {"slow", Demo::Mode::kSlow}}),
      });
  return kTable;
}

// Applies {key: value} over the defaults; the error message, or "" when it was accepted.
std::string error_of(const std::string& key, const std::string& value) {
  Demo d;
  const Status st = demo_table().apply({{key, value}}, d);
  if (st.ok()) return "";
  EXPECT_EQ(st.code(), ErrorCode::kInvalidArgument) << st.message();
  return st.message();
}

Demo applied(const std::string& key, const std::string& value) {
  Demo d;
  const Status st = demo_table().apply({{key, value}}, d);
  EXPECT_TRUE(st.ok()) << key << " = '" << value << "': " << st.message();
  return d;
}

TEST(ConfigTable, DefaultsPrintCanonically) {
  const KeyValues expected = {
      {"demo.big", "7"},
      {"demo.coef", "0.5"},
      {"demo.count", "4"},
      {"demo.flavour", "a"},
      {"demo.mode", "fast"},
      {"demo.name", "x"},
      {"demo.offset", "-1"},
      {"demo.on", "true"},
      {"demo.seed", "1"},
      {"demo.wild", "0"},
      {"extra.precise", "0.10000000000000001"},
  };
  EXPECT_EQ(demo_table().to_key_values(Demo{}), expected);
  Demo d;
  const Status st = demo_table().apply(expected, d);
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(demo_table().to_key_values(d), expected);
}

TEST(ConfigTable, BoolsAreTrueOrFalseOnly) {
  EXPECT_FALSE(applied("demo.on", "false").on);
  EXPECT_TRUE(applied("demo.on", "true").on);
  EXPECT_EQ(error_of("demo.on", "1"), "config key 'demo.on' = '1': expected true or false");
  for (const char* bad : {"0", "True", "FALSE", "yes", "no", "on", " true", "true ", ""})
    EXPECT_NE(error_of("demo.on", bad), "") << "'" << bad << "'";
}

TEST(ConfigTable, WholeNumbersArePlainDecimalsWithinBounds) {
  EXPECT_EQ(applied("demo.count", "12").count, 12);
  EXPECT_EQ(applied("demo.count", "100").count, 100);
  EXPECT_EQ(applied("demo.big", "-5").big, -5);
  EXPECT_EQ(applied("demo.big", "1000000000000").big, 1000000000000);
  EXPECT_EQ(applied("demo.seed", "1000").seed, 1000u);
  EXPECT_EQ(error_of("demo.count", "1e2"), "config key 'demo.count' = '1e2': expected a whole number in [1, 100]");
  for (const char* bad : {"+5", " 5", "5 ", "0x10", "1.0", "", "12x", "-", "5,0", "99999999999999999999"})
    EXPECT_EQ(error_of("demo.count", bad),
              "config key 'demo.count' = '" + std::string(bad) + "': expected a whole number in [1, 100]");
  EXPECT_EQ(error_of("demo.count", "101"), "demo.count = 101 is out of range: expected a whole number in [1, 100]");
  EXPECT_EQ(error_of("demo.count", "0"), "demo.count = 0 is out of range: expected a whole number in [1, 100]");
  EXPECT_NE(error_of("demo.big", "1000000000001"), "");
  EXPECT_NE(error_of("demo.big", "-6"), "");
  EXPECT_EQ(error_of("demo.seed", "-1"), "config key 'demo.seed' = '-1': expected a whole number in [0, 1000]");
  EXPECT_NE(error_of("demo.seed", "1001"), "");
}

TEST(ConfigTable, RealNumbersArePlainFiniteDecimals) {
  EXPECT_EQ(applied("demo.coef", "0.25").coef, 0.25);
  EXPECT_EQ(applied("demo.coef", ".5").coef, 0.5);
  EXPECT_EQ(applied("demo.coef", "5e-1").coef, 0.5);
  EXPECT_EQ(applied("demo.coef", "0").coef, 0.0);
  EXPECT_EQ(applied("demo.offset", "-1E+2").offset, -100.0);
  EXPECT_EQ(applied("demo.offset", "3.").offset, 3.0);
  EXPECT_EQ(applied("demo.offset", "1e-320").offset, 1e-320);  // subnormal: finite, kept
  EXPECT_EQ(error_of("demo.offset", "inf"), "config key 'demo.offset' = 'inf': expected a finite decimal number");
  for (const char* bad :
       {"inf",    "-inf", "+inf", "nan", "NaN", "-nan", "infinity", "0x1p3", "0x10", " 1",    "1 ", "1e999",
        "-1e999", "1e",   "e5",   "-",   ".",   "+1",   "1,5",      "1e+",   "",     "1.2.3", "--1"})
    EXPECT_EQ(error_of("demo.offset", bad),
              "config key 'demo.offset' = '" + std::string(bad) + "': expected a finite decimal number")
        << "'" << bad << "'";
  EXPECT_EQ(error_of("demo.coef", "1"), "demo.coef = 1 is out of range: expected a finite decimal number in [0, 1)");
  EXPECT_EQ(error_of("demo.coef", "-0.1"),
            "demo.coef = -0.1 is out of range: expected a finite decimal number in [0, 1)");
  EXPECT_EQ(error_of("extra.precise", "0"), "extra.precise = 0 is out of range: expected a finite decimal number > 0");
}

TEST(ConfigTable, NonFiniteOnlyWhereAllowedAndThenExactly) {
  EXPECT_TRUE(std::isinf(applied("demo.wild", "inf").wild));
  EXPECT_LT(applied("demo.wild", "-inf").wild, 0);
  EXPECT_TRUE(std::isnan(applied("demo.wild", "nan").wild));
  EXPECT_EQ(applied("demo.wild", "2.5").wild, 2.5);
  for (const char* bad : {"Inf", "NAN", "infinity", "+inf", " inf"}) EXPECT_NE(error_of("demo.wild", bad), "") << bad;
  Demo d;
  d.wild = -std::numeric_limits<double>::infinity();
  EXPECT_EQ(demo_table().to_key_values(d).at("demo.wild"), "-inf");
  d.wild = std::nan("");
  EXPECT_EQ(demo_table().to_key_values(d).at("demo.wild"), "nan");
  EXPECT_TRUE(demo_table().check(d).ok());
}

TEST(ConfigTable, StringsHaveNoSurroundingSpacesOrControlCharacters) {
  EXPECT_EQ(applied("demo.name", "a b").name, "a b");
  EXPECT_EQ(applied("demo.name", "").name, "");
  EXPECT_EQ(error_of("demo.name", " x"),
            "config key 'demo.name' = ' x': expected text without leading or trailing spaces or control characters");
  for (const char* bad : {"x ", "\tx", "a\tb", "a\rb", "a\x7f"}) EXPECT_NE(error_of("demo.name", bad), "") << bad;
  // A newline is shown escaped: the message stays one line.
  const std::string nl = error_of("demo.name", "a\nb");
  EXPECT_NE(nl.find("'a\\nb'"), std::string::npos) << nl;
  EXPECT_EQ(nl.find('\n'), std::string::npos) << nl;
}

TEST(ConfigTable, ChoicesAreOneOfTheirNames) {
  EXPECT_EQ(applied("demo.flavour", "b").flavour, "b");
  EXPECT_EQ(error_of("demo.flavour", "c"), "config key 'demo.flavour' = 'c': expected one of a, b");
  EXPECT_NE(error_of("demo.flavour", " a"), "");
  EXPECT_EQ(applied("demo.mode", "slow").mode, Demo::Mode::kSlow);
  EXPECT_EQ(error_of("demo.mode", "Slow"), "config key 'demo.mode' = 'Slow': expected one of fast, slow");
  Demo d;
  d.mode = Demo::Mode::kSlow;
  EXPECT_EQ(demo_table().to_key_values(d).at("demo.mode"), "slow");
}

TEST(ConfigTable, UnknownKeysUnderItsPrefixesAreErrorsWithTheNearestKey) {
  EXPECT_EQ(
      error_of("demo.cont", "3"),
      "unknown config key 'demo.cont' (did you mean 'demo.count'? demo. keys: on, count, big, seed, coef, offset, "
      "wild, name, flavour, mode)");
  EXPECT_EQ(error_of("extra.precis", "3"),
            "unknown config key 'extra.precis' (did you mean 'extra.precise'? extra. keys: precise)");
  const std::string far = error_of("demo.zzzzzzzzzz", "3");
  EXPECT_EQ(far.find("did you mean"), std::string::npos) << far;
  EXPECT_NE(far.find("unknown config key 'demo.zzzzzzzzzz'"), std::string::npos) << far;
  // Other prefixes are not this table's: ignored (a checkpoint's whole metadata may be passed).
  EXPECT_EQ(error_of("job_id", "j1"), "");
  EXPECT_EQ(error_of("demox.count", "nonsense"), "");
}

TEST(ConfigTable, FirstErrorInKeyOrderStopsAndLeavesTheRest) {
  Demo d;
  const Status st = demo_table().apply({{"demo.count", "7"}, {"demo.coef", "2"}, {"demo.on", "false"}}, d);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("demo.coef = 2"), std::string::npos) << st.message();
}

TEST(ConfigTable, CheckNamesTheFirstFieldOutOfBounds) {
  EXPECT_TRUE(demo_table().check(Demo{}).ok());
  Demo d;
  d.count = 0;
  EXPECT_EQ(demo_table().check(d).message(), "demo.count = 0 is out of range: expected a whole number in [1, 100]");
  d = Demo{};
  d.coef = std::numeric_limits<double>::infinity();
  EXPECT_EQ(demo_table().check(d).message(),
            "demo.coef = inf is out of range: expected a finite decimal number in [0, 1)");
  d = Demo{};
  d.offset = std::nan("");
  EXPECT_FALSE(demo_table().check(d).ok());
  d = Demo{};
  d.flavour = "c";
  EXPECT_FALSE(demo_table().check(d).ok());
  d = Demo{};
  d.name = "trailing ";
  EXPECT_FALSE(demo_table().check(d).ok());
  d = Demo{};
  d.mode = static_cast<Demo::Mode>(7);
  EXPECT_FALSE(demo_table().check(d).ok());
}

TEST(ConfigFormat, DoublesShortestOr17SignificantAndReadBackExactly) {
  EXPECT_EQ(format_double(0.1, DoubleFormat::kShortest), "0.1");
  EXPECT_EQ(format_double(3e-4, DoubleFormat::kShortest), "3e-04");
  EXPECT_EQ(format_double(0.0025, DoubleFormat::kShortest), "0.0025");
  EXPECT_EQ(format_double(1e-8, DoubleFormat::kShortest), "1e-08");
  EXPECT_EQ(format_double(-20, DoubleFormat::kShortest), "-20");
  EXPECT_EQ(format_double(0.005, DoubleFormat::kSignificant17), "0.0050000000000000001");
  EXPECT_EQ(format_double(0.5, DoubleFormat::kSignificant17), "0.5");
  EXPECT_EQ(format_double(1e300, DoubleFormat::kSignificant17), "1.0000000000000001e+300");
  Spec any("demo.x", Kind::kDouble);
  for (double v : {0.1, 1.0 / 3, -2.5e-7, 6.02214076e23, 5e-324, 1.7976931348623157e308}) {
    for (DoubleFormat f : {DoubleFormat::kShortest, DoubleFormat::kSignificant17}) {
      const std::string text = format_double(v, f);
      auto back = parse_double(any, text);
      ASSERT_TRUE(back.ok()) << text << ": " << back.status().message();
      EXPECT_EQ(std::memcmp(&*back, &v, sizeof v), 0) << text;
    }
  }
}

TEST(ConfigPrefixes, OneListEachEndingInADot) {
  for (size_t i = 0; i < kConfigPrefixes.size(); ++i) {
    EXPECT_EQ(kConfigPrefixes[i].prefix.back(), '.');
    for (size_t j = 0; j < i; ++j) EXPECT_NE(kConfigPrefixes[i].prefix, kConfigPrefixes[j].prefix);
  }
}

TEST(ConfigPrefixes, AJobConfigKeyNeedsAKnownPrefix) {
  for (const char* ok : {"droq.lr", "scene.hand", "task.reward", "bc.lr", "droq.anything_the_table_will_judge"})
    EXPECT_TRUE(check_job_config_key(ok).ok()) << ok;
  EXPECT_EQ(check_job_config_key("drq.lr").message(),
            "config key 'drq.lr' has an unknown prefix 'drq.' (did you mean 'droq.'? known prefixes: scene., task., "
            "learner., droq., bc., dagger., job.)");
  EXPECT_EQ(check_job_config_key("trainer.lr").message(),
            "config key 'trainer.lr' has an unknown prefix 'trainer.' (known prefixes: scene., task., learner., droq., "
            "bc., dagger., job.)");
  EXPECT_EQ(check_job_config_key("seed").message(),
            "config key 'seed' has no prefix (known prefixes: scene., task., learner., droq., bc., dagger., job.)");
  EXPECT_NE(check_job_config_key(".lr").message().find("has no prefix"), std::string::npos);
  EXPECT_EQ(check_job_config_key("droq.lr ").message(),
            "config key 'droq.lr ' is not a valid key: keys use only letters, digits, '_', '.' and '-'");
  EXPECT_FALSE(check_job_config_key("").ok());
  EXPECT_FALSE(check_job_config_key("droq.l\nr").ok());
  const Status job = check_job_config_key("job.step_budget");
  EXPECT_EQ(job.code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(job.message().find("config key 'job.step_budget' is not a job setting"), std::string::npos)
      << job.message();
}

TEST(ConfigPrefixes, ValueTextMustSurviveAKeyValueLine) {
  EXPECT_TRUE(check_value_text("scene.hand", "x y").ok());
  EXPECT_TRUE(check_value_text("scene.hand", "").ok());
  EXPECT_EQ(check_value_text("scene.hand", " x").message(),
            "config key 'scene.hand' = ' x': a value has no leading or trailing spaces and no control characters");
  for (const char* bad : {"x ", "\tx", "a\nb", "a\rb", "a\x01"}) EXPECT_FALSE(check_value_text("k.k", bad).ok()) << bad;
}

TEST(ConfigGetters, OneKeyStrictlyWithAFallback) {
  const KeyValues kv = {
      {"droq.warmup_steps", "200"}, {"droq.bad", "5e3"}, {"droq.neg", "-1"}, {"droq.on", "1"}, {"droq.x", "0.5"},
      {"droq.inf", "inf"}};
  EXPECT_EQ(*config_int(kv, "droq.warmup_steps", 5000, 0, 1000000000), 200);
  EXPECT_EQ(*config_int(kv, "droq.absent", 5000, 0, 1000000000), 5000);
  EXPECT_EQ(config_int(kv, "droq.bad", 5000, 0, 1000000000).status().message(),
            "config key 'droq.bad' = '5e3': expected a whole number in [0, 1000000000]");
  EXPECT_EQ(config_int(kv, "droq.neg", 5, 0, 10).status().message(),
            "droq.neg = -1 is out of range: expected a whole number in [0, 10]");
  EXPECT_EQ(config_bool(kv, "droq.on", false).status().message(), "config key 'droq.on' = '1': expected true or false");
  EXPECT_TRUE(*config_bool(kv, "droq.absent", true));
  EXPECT_EQ(*config_double(kv, "droq.x", 1, closed(0, 1)), 0.5);
  EXPECT_FALSE(config_double(kv, "droq.inf", 1, finite()).ok());
}

TEST(ConfigNearest, OnlyCloseEnoughToBeATypo) {
  EXPECT_EQ(nearest("droq.hiden", {"droq.hidden", "droq.layers"}), "droq.hidden");
  EXPECT_EQ(nearest("drq.", {"scene.", "task.", "droq.", "job."}), "droq.");
  EXPECT_EQ(nearest("learner.", {"scene.", "task.", "droq.", "job."}), "");
  EXPECT_EQ(nearest("x", {}), "");
  EXPECT_EQ(nearest("task.energy", {"task.energy_coef", "task.ot_delta"}), "task.energy_coef");
  EXPECT_EQ(nearest("task.ot", {"task.ot_delta", "task.ot_margin"}), "");  // which one: none
}

}  // namespace
}  // namespace pianola::config
