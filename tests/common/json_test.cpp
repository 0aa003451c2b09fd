#include <gtest/gtest.h>

#include <limits>

#include "common/json.h"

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

TEST(Json, NonFiniteNumbersBecomeNull) {
  Transition t;
  t.reward = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(to_json(t).find("\"reward\":null"), std::string::npos);
}

}  // namespace
}  // namespace pianola
