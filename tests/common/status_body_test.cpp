// Reading the daemon's status body (common/scheduling/client.h): the human table and the counts,
// including bodies whose strings look like members.
#include <gtest/gtest.h>

#include "common/scheduling/client.h"

namespace pianola::scheduler {
namespace {

TEST(StatusBody, TextIsTheDecodedTextMember) {
  EXPECT_EQ(status_text(R"({"queues":[],"text":"QUEUE  \"a\"\tb\n\u00e9 \\ end\n"})"),
            "QUEUE  \"a\"\tb\n\xc3\xa9 \\ end\n");
}

TEST(StatusBody, TextOfABodyThatIsNotJsonOrHasNoTextIsTheBody) {
  EXPECT_EQ(status_text("no scheduler answered"), "no scheduler answered");
  EXPECT_EQ(status_text(R"({"queues":[]})"), R"({"queues":[]})");
  EXPECT_EQ(status_text(R"({"text":5})"), R"({"text":5})");
}

TEST(StatusBody, NumberIsTheFirstMemberInDocumentOrder) {
  const std::string body = R"({"queues":[{"queue_id":"q2","title":"\"queued\":99","counts":{"queued":3,"leased":1}},)"
                           R"({"queue_id":"q1","counts":{"queued":7,"leased":0}}],"jobs":[],"text":"\"queued\":42"})";
  EXPECT_EQ(status_number(body, "queued"), 3u);  // not 99 or 42 (inside strings), not 7 (later)
  EXPECT_EQ(status_number(body, "leased"), 1u);
  EXPECT_EQ(status_number(body, "succeeded"), std::nullopt);
}

TEST(StatusBody, NumberSkipsMembersThatAreNotUnsignedNumbers) {
  EXPECT_EQ(status_number(R"({"a":{"queued":"3"},"b":{"queued":-1},"c":{"queued":4}})", "queued"), 4u);
  EXPECT_EQ(status_number("queued: 5", "queued"), std::nullopt);
  EXPECT_EQ(status_number(R"({"queued":5)", "queued"), std::nullopt);  // truncated: not JSON
}

}  // namespace
}  // namespace pianola::scheduler
