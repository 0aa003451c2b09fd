#include "common/json.h"

#include <limits>

#include <gtest/gtest.h>

namespace pianola {
namespace {

TEST(Json, MessagesPrintAsOneObjectWithEveryField) {
  EpisodeStats e;
  e.job_id = "j\"1";
  e.mode = EpisodeMode::kEval;
  e.f1 = 0.5f;
  e.terms.energy = -0.25f;
  const std::string s = to_json(e);
  EXPECT_EQ(s.front(), '{');
  EXPECT_EQ(s.back(), '}');
  EXPECT_NE(s.find("\"job_id\":\"j\\\"1\""), std::string::npos) << s;
  EXPECT_NE(s.find("\"mode\":1"), std::string::npos) << s;
  EXPECT_NE(s.find("\"f1\":0.5"), std::string::npos) << s;
  EXPECT_NE(s.find("\"terms\":{\"key_press\":0,"), std::string::npos) << s;
  EXPECT_NE(s.find("\"energy\":-0.25"), std::string::npos) << s;
}

TEST(Json, LongArraysShortenOnlyWhenAsked) {
  Tensor t{"w", {10}, std::vector<float>(10, 1.0f)};
  EXPECT_NE(to_json(t).find("[1,1,1,1,1,1,1,1,1,1]"), std::string::npos);
  JsonOptions o;
  o.max_array = 2;
  EXPECT_NE(to_json(t, o).find("[1,1,\"... 8 more\"]"), std::string::npos) << to_json(t, o);
}

// Each number is the shortest text that reads back to the same value of its field's own type: a
// float32 is not printed as the double it widens to, and a double keeps all its digits.
TEST(Json, NumbersAreShortestExactForTheirOwnType) {
  Tensor t{"w", {3}, {0.001f, 1.0f / 3.0f, -1e-30f}};
  EXPECT_NE(to_json(t).find("\"values\":[0.001,0.33333334,-1e-30]"), std::string::npos) << to_json(t);
  Note n;
  n.onset_s = 0.1 + 0.2;
  n.offset_s = 12.345678901234;
  const std::string s = to_json(n);
  EXPECT_NE(s.find("\"onset_s\":0.30000000000000004"), std::string::npos) << s;
  EXPECT_NE(s.find("\"offset_s\":12.345678901234"), std::string::npos) << s;
  EpisodeStats e;
  e.wall_s = 1.0 / 3.0;
  const std::string w = to_json(e);
  const size_t at = w.find("\"wall_s\":");
  ASSERT_NE(at, std::string::npos);
  EXPECT_EQ(std::stod(w.substr(at + 9)), 1.0 / 3.0) << w;  // reads back exactly
}

TEST(Json, NonFiniteNumbersBecomeNull) {
  Transition t;
  t.reward = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(to_json(t).find("\"reward\":null"), std::string::npos);
}

}  // namespace
}  // namespace pianola
