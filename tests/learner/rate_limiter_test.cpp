#include "learner/rate_limiter.h"

#include <atomic>
#include <chrono>
#include <thread>

#include <gtest/gtest.h>

namespace pianola::learner {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

TEST(SamplesPerInsertLimiter, NothingBeforeMinSize) {
  SamplesPerInsertLimiter limiter(1.0, 10, 100.0);
  for (int i = 0; i < 9; ++i) {
    limiter.record_insert();
    EXPECT_FALSE(limiter.try_sample(1)) << "after " << i + 1 << " inserts";
  }
  limiter.record_insert();
  EXPECT_TRUE(limiter.try_sample(1));
  EXPECT_EQ(limiter.samples(), 1);
  EXPECT_EQ(limiter.inserts(), 10);
}

TEST(SamplesPerInsertLimiter, OneBatchPerInsertAtSpiEqualToBatch) {
  // spi 256, batch 256, no error buffer: after the warm-up exactly one batch per insert, and no
  // catch-up burst for the warm-up inserts.
  const int64_t kMin = 100, kBatch = 256;
  SamplesPerInsertLimiter limiter(256.0, kMin, 0.0);
  int64_t batches = 0;
  for (int64_t i = 1; i <= 5000; ++i) {
    limiter.record_insert();
    int this_insert = 0;
    while (limiter.try_sample(kBatch)) ++this_insert, ++batches;
    EXPECT_EQ(this_insert, i > kMin ? 1 : 0) << "insert " << i;
    EXPECT_EQ(batches, std::max<int64_t>(0, i - kMin));
  }
  EXPECT_EQ(limiter.samples(), batches * kBatch);
}

TEST(SamplesPerInsertLimiter, RatioHeldWithinErrorBuffer) {
  // spi 128 with batch 256: one batch per two inserts; the lead never exceeds the error buffer.
  const double kSpi = 128, kBuffer = 1024;
  const int64_t kMin = 50, kBatch = 256;
  SamplesPerInsertLimiter limiter(kSpi, kMin, kBuffer);
  for (int64_t i = 1; i <= 20000; ++i) {
    limiter.record_insert();
    while (limiter.try_sample(kBatch)) {
    }
    if (i >= kMin) {
      const double lead = static_cast<double>(limiter.samples()) - static_cast<double>(i - kMin) * kSpi;
      EXPECT_LE(lead, kBuffer);
      EXPECT_GT(lead, kBuffer - static_cast<double>(kBatch)) << "the sampler was held back more than one batch";
    }
  }
  const double ratio = static_cast<double>(limiter.samples()) / static_cast<double>(limiter.inserts() - kMin);
  EXPECT_NEAR(ratio, kSpi, kSpi * 0.01);
}

TEST(SamplesPerInsertLimiter, WaitUnblocksWhenAnotherThreadInserts) {
  SamplesPerInsertLimiter limiter(1.0, 5, 0.0);
  for (int i = 0; i < 5; ++i) limiter.record_insert();
  EXPECT_FALSE(limiter.try_sample(1));  // needs one more insert
  std::atomic<bool> returned{false};
  bool result = false;
  const auto start = Clock::now();
  std::thread waiter([&] {
    result = limiter.wait_to_sample(1, 10s);
    returned = true;
  });
  std::this_thread::sleep_for(50ms);
  EXPECT_FALSE(returned.load());
  limiter.record_insert();
  waiter.join();
  EXPECT_TRUE(result);
  EXPECT_LT(Clock::now() - start, 5s);
  EXPECT_EQ(limiter.samples(), 1);
}

TEST(SamplesPerInsertLimiter, WaitTimesOut) {
  SamplesPerInsertLimiter limiter(1.0, 5, 0.0);
  const auto start = Clock::now();
  EXPECT_FALSE(limiter.wait_to_sample(1, 60ms));
  EXPECT_GE(Clock::now() - start, 60ms);
  EXPECT_EQ(limiter.samples(), 0);
  EXPECT_GE(limiter.blocked_seconds(), 0.055);
}

TEST(SamplesPerInsertLimiter, CloseWakesWaiters) {
  SamplesPerInsertLimiter limiter(1.0, 5, 0.0);
  bool r1 = true, r2 = true;
  const auto start = Clock::now();
  std::thread w1([&] { r1 = limiter.wait_to_sample(1, 30s); });
  std::thread w2([&] { r2 = limiter.wait_to_sample(4, 30s); });
  std::this_thread::sleep_for(50ms);
  limiter.close();
  w1.join();
  w2.join();
  EXPECT_FALSE(r1);
  EXPECT_FALSE(r2);
  EXPECT_LT(Clock::now() - start, 10s);
  // Closed for good: even with enough inserts nothing is sampled.
  for (int i = 0; i < 100; ++i) limiter.record_insert();
  EXPECT_FALSE(limiter.try_sample(1));
  EXPECT_FALSE(limiter.wait_to_sample(1, 1s));
}

TEST(SamplesPerInsertLimiter, BlockedSecondsGrowWhileBlocked) {
  SamplesPerInsertLimiter limiter(1.0, 1, 0.0);
  limiter.record_insert();  // the min_size-th insert gives no credit yet
  EXPECT_FALSE(limiter.try_sample(1));
  EXPECT_EQ(limiter.blocked_seconds(), 0.0);
  bool result = false;
  std::thread waiter([&] { result = limiter.wait_to_sample(1, 30s); });
  // Until the waiter has started waiting (a loaded machine may start it late).
  const auto give_up = Clock::now() + 10s;
  while (limiter.blocked_seconds() == 0.0 && Clock::now() < give_up) std::this_thread::sleep_for(1ms);
  const double during1 = limiter.blocked_seconds();
  std::this_thread::sleep_for(60ms);
  const double during2 = limiter.blocked_seconds();
  EXPECT_GT(during1, 0.0);
  EXPECT_GE(during2, during1 + 0.055);
  limiter.record_insert();
  waiter.join();
  EXPECT_TRUE(result);
  const double after = limiter.blocked_seconds();
  EXPECT_GE(after, during2);
  // Not blocked any more: the total stays put, and a wait that needs no waiting adds nothing.
  std::this_thread::sleep_for(30ms);
  EXPECT_EQ(limiter.blocked_seconds(), after);
  limiter.record_insert();
  EXPECT_TRUE(limiter.wait_to_sample(1, 1s));
  EXPECT_EQ(limiter.blocked_seconds(), after);
}

// The insert side: an actor that inserts only up to insert_limit() and a learner that samples
// whenever allowed never deadlock, and hold updates / (inserts - min_size) at the configured ratio
// whichever side is faster. Checked at the ratios users pick (1, 0.25, 0.05) with batch 256.
TEST(SamplesPerInsertLimiter, InsertLimitHoldsTheRatioFromBothSides) {
  const int64_t kMin = 1000, kBatch = 256, kSlack = 64;
  for (const double ratio : {1.0, 0.25, 0.05}) {
    for (const int inserts_per_round : {1, 7, 100}) {  // actors slower or faster than the learner
      SamplesPerInsertLimiter limiter(ratio * kBatch, kMin, 4.0 * kBatch, kSlack);
      EXPECT_EQ(limiter.insert_limit(), kMin + kSlack);
      for (int round = 0; round < 20000; ++round) {
        for (int i = 0; i < inserts_per_round && limiter.inserts() < limiter.insert_limit(); ++i)
          limiter.record_insert();
        // When the learner may not sample, the actor may insert: the two sides never lock each other out.
        if (!limiter.try_sample(kBatch)) {
          ASSERT_LT(limiter.inserts(), limiter.insert_limit()) << "deadlock at ratio " << ratio << ", round " << round;
        }
        EXPECT_LE(limiter.inserts(), limiter.insert_limit()) << "the actor side overran the limit";
      }
      const double data = static_cast<double>(limiter.inserts() - kMin);
      ASSERT_GT(data, 0);
      const double achieved = static_cast<double>(limiter.samples() / kBatch) / data;
      EXPECT_NEAR(achieved / ratio, 1.0, 0.1) << "ratio " << ratio << ", " << inserts_per_round << " inserts a round";
    }
  }
}

TEST(SamplesPerInsertLimiter, InsertLimitFollowsSamples) {
  // spi 64 (ratio 0.25 with batch 256): each batch allows 4 more inserts.
  SamplesPerInsertLimiter limiter(64.0, 10, 0.0, 5);
  EXPECT_EQ(limiter.insert_limit(), 15);
  for (int i = 0; i < 10 + 4; ++i) limiter.record_insert();
  ASSERT_TRUE(limiter.try_sample(256));
  EXPECT_EQ(limiter.insert_limit(), 10 + 4 + 5);
  limiter.record_insert();
  EXPECT_FALSE(limiter.try_sample(256));  // only 1 of the 4 inserts the next batch needs
  EXPECT_EQ(limiter.insert_limit(), 19);  // unchanged until another batch is sampled
}

}  // namespace
}  // namespace pianola::learner
