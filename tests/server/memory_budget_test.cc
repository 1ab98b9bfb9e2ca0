// MemoryBudget and MemoryHold: reservations within the limit, and a reserve
// that waits for lingering holds (window solves of dropped sessions) only
// where their return would make it fit. No test asserts a time: a wait that
// should not happen is given an hour, so it would hang the test, not pass it.
#include "server/memory_budget.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <thread>
#include <utility>
#include <vector>

namespace mend::server {
namespace {

using namespace std::chrono_literals;

TEST(MemoryBudget, ReservesWithinTheLimitOnly) {
  MemoryBudget budget(100);
  EXPECT_TRUE(budget.TryReserve(60));
  EXPECT_FALSE(budget.TryReserve(41));
  EXPECT_TRUE(budget.TryReserve(40));
  EXPECT_FALSE(budget.TryReserve(1));
  EXPECT_FALSE(budget.TryReserve(~uint64_t{0}));
  budget.Release(100);
  EXPECT_EQ(budget.reserved(), 0u);
  EXPECT_FALSE(budget.TryReserve(101));
}

TEST(MemoryBudget, AHoldGivesItsBytesBackOnceWhateverItsKind) {
  auto budget = std::make_shared<MemoryBudget>(100);
  ASSERT_TRUE(budget->TryReserve(70));
  {
    MemoryHold held(budget, 30);
    MemoryHold lingering(budget, 40, MemoryHold::Kind::kLingering);
    EXPECT_EQ(budget->lingering(), 40u);
    MemoryHold moved = std::move(lingering);
    EXPECT_EQ(lingering.bytes(), 0u);
    EXPECT_EQ(budget->lingering(), 40u);
    moved.Reset();
    EXPECT_EQ(budget->reserved(), 30u);
    EXPECT_EQ(budget->lingering(), 0u);
    moved.Reset();  // nothing more
    EXPECT_EQ(budget->reserved(), 30u);
  }
  EXPECT_EQ(budget->reserved(), 0u);
}

TEST(MemoryBudget, ReserveWaitingReturnsAtOnceWhereWaitingCannotHelp) {
  auto budget = std::make_shared<MemoryBudget>(100);
  ASSERT_TRUE(budget->TryReserve(80));
  // Nothing lingers: the 80 are held by running streams, which do not end by
  // themselves.
  EXPECT_FALSE(budget->ReserveWaiting(30, 1h));
  MemoryHold held(budget, 50);
  MemoryHold lingering(budget, 30, MemoryHold::Kind::kLingering);
  // 50 firm and 30 lingering of 100: 60 would not fit even once the 30 are back.
  EXPECT_FALSE(budget->ReserveWaiting(60, 1h));
  EXPECT_FALSE(budget->ReserveWaiting(101, 1h));
  // What fits now is reserved at once, lingering or not.
  EXPECT_TRUE(budget->ReserveWaiting(20, 1h));
  EXPECT_EQ(budget->reserved(), 100u);
  budget->Release(20);
}

TEST(MemoryBudget, ReserveWaitingWaitsForALingeringHoldGivenBackElsewhere) {
  for (int round = 0; round < 50; ++round) {
    auto budget = std::make_shared<MemoryBudget>(100);
    ASSERT_TRUE(budget->TryReserve(90));
    MemoryHold firm(budget, 40);
    auto lingering = std::make_unique<MemoryHold>(budget, 50, MemoryHold::Kind::kLingering);
    // Given back on another thread, at once or a little later: a release
    // racing the waiter's look is never missed (the wait is an hour).
    std::thread solver([&, round] {
      if (round % 2) std::this_thread::sleep_for(std::chrono::milliseconds(round % 5));
      lingering.reset();
    });
    EXPECT_TRUE(budget->ReserveWaiting(60, 1h)) << round;
    solver.join();
    EXPECT_EQ(budget->reserved(), 100u);
    EXPECT_EQ(budget->lingering(), 0u);
    budget->Release(60);
  }
}

TEST(MemoryBudget, ReserveWaitingGivesUpAfterItsWaitAndReservesNothing) {
  auto budget = std::make_shared<MemoryBudget>(100);
  ASSERT_TRUE(budget->TryReserve(50));
  MemoryHold lingering(budget, 50, MemoryHold::Kind::kLingering);
  EXPECT_FALSE(budget->ReserveWaiting(60, 20ms));
  EXPECT_EQ(budget->reserved(), 50u);
  EXPECT_FALSE(budget->ReserveWaiting(60, 0ms));
  lingering.Reset();
  EXPECT_TRUE(budget->ReserveWaiting(60, 0ms));
  EXPECT_EQ(budget->reserved(), 60u);
}

// Several waiters and one release: as many as fit get their bytes, the
// others give up once nothing lingers.
TEST(MemoryBudget, WaitersTakeWhatComesBackAndNoMore) {
  auto budget = std::make_shared<MemoryBudget>(100);
  ASSERT_TRUE(budget->TryReserve(100));
  MemoryHold firm(budget, 40);
  auto lingering = std::make_unique<MemoryHold>(budget, 60, MemoryHold::Kind::kLingering);
  std::vector<std::thread> waiters;
  std::atomic<int> got{0};
  for (int i = 0; i < 4; ++i)
    waiters.emplace_back([&] {
      if (budget->ReserveWaiting(25, 1h)) got.fetch_add(1);
    });
  std::this_thread::sleep_for(10ms);  // most of them waiting (not required)
  lingering.reset();
  for (std::thread& t : waiters) t.join();
  EXPECT_EQ(got.load(), 2);  // 60 back: two of 25, not three
  EXPECT_EQ(budget->reserved(), 90u);
  budget->Release(50);
}

}  // namespace
}  // namespace mend::server
