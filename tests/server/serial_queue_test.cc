// SerialQueue on a real thread pool: tasks run one at a time in the order
// given, whoever posts them and whether a caller claimed the queue to run one
// itself.
#include "server/serial_queue.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <future>
#include <mutex>
#include <thread>
#include <vector>

#include <boost/asio/thread_pool.hpp>

namespace mend::server {
namespace {

using namespace std::chrono_literals;

// Records the order tasks ran in and whether two ever ran at once.
struct Log {
  void Enter(int id) {
    if (running.fetch_add(1) != 0) overlapped = true;
    std::lock_guard lock(mu);
    order.push_back(id);
  }
  void Leave() { running.fetch_sub(1); }
  std::atomic<int> running{0};
  std::atomic<bool> overlapped{false};
  std::mutex mu;
  std::vector<int> order;
};

void WaitFor(std::atomic<int>& done, int n) {
  for (int i = 0; i < 20000 && done.load() < n; ++i) std::this_thread::sleep_for(1ms);
  ASSERT_EQ(done.load(), n);
}

TEST(SerialQueue, RunsTasksOneAtATimeInTheOrderPosted) {
  boost::asio::thread_pool pool(4);
  auto queue = SerialQueue::Create(pool.get_executor());
  Log log;
  std::atomic<int> done{0};
  for (int i = 0; i < 2000; ++i)
    queue->Post([&, i] {
      log.Enter(i);
      log.Leave();
      done.fetch_add(1);
    });
  WaitFor(done, 2000);
  pool.join();
  EXPECT_FALSE(log.overlapped);
  for (int i = 0; i < 2000; ++i) ASSERT_EQ(log.order[i], i);
}

// Four threads post and claim at once, each its own numbered tasks: each
// thread's tasks run in its order, never two tasks at once, and a claim is
// granted only when nothing is queued or running.
TEST(SerialQueue, PostsAndClaimsFromManyThreadsKeepEachThreadsOrder) {
  boost::asio::thread_pool pool(2);
  auto queue = SerialQueue::Create(pool.get_executor());
  Log log;
  std::atomic<int> done{0}, claimed{0};
  constexpr int kThreads = 4, kTasks = 3000;
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      for (int i = 0; i < kTasks; ++i) {
        const int id = t * kTasks + i;
        if (i % 3 == 0 && queue->TryClaim()) {
          claimed.fetch_add(1);
          log.Enter(id);
          log.Leave();
          queue->Release();
          done.fetch_add(1);
        } else {
          queue->Post([&, id] {
            log.Enter(id);
            log.Leave();
            done.fetch_add(1);
          });
        }
        if (i % 100 == 0) std::this_thread::yield();
      }
    });
  for (std::thread& t : threads) t.join();
  WaitFor(done, kThreads * kTasks);
  pool.join();
  EXPECT_FALSE(log.overlapped);
  std::vector<int> last(kThreads, -1);
  for (int id : log.order) {
    const int t = id / kTasks, i = id % kTasks;
    ASSERT_GT(i, last[t]) << "thread " << t;
    last[t] = i;
  }
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(last[t], kTasks - 1);
}

// A claim holds the queue: a task posted meanwhile waits for Release, and no
// second claim is granted until the queue is idle again.
TEST(SerialQueue, AClaimHoldsTheQueueUntilReleased) {
  boost::asio::thread_pool pool(2);
  auto queue = SerialQueue::Create(pool.get_executor());
  ASSERT_TRUE(queue->TryClaim());
  EXPECT_FALSE(queue->TryClaim());
  std::promise<void> ran;
  auto ran_future = ran.get_future();
  queue->Post([&] { ran.set_value(); });
  EXPECT_EQ(queue->queued(), 1u);
  EXPECT_EQ(ran_future.wait_for(50ms), std::future_status::timeout);
  EXPECT_FALSE(queue->TryClaim());  // something is queued
  queue->Release();
  EXPECT_EQ(ran_future.wait_for(10s), std::future_status::ready);
  // Idle again once that task's turn is over.
  bool claimed = false;
  for (int i = 0; i < 10000 && !(claimed = queue->TryClaim()); ++i) std::this_thread::sleep_for(1ms);
  ASSERT_TRUE(claimed);
  queue->Release();
  pool.join();
}

// One worker, two queues: a queue whose tasks keep coming gives the worker
// up after each turn, so the other queue's task still runs.
TEST(SerialQueue, ABusyQueueDoesNotKeepTheWorkerFromTheOthers) {
  boost::asio::thread_pool pool(1);
  auto busy = SerialQueue::Create(pool.get_executor());
  auto other = SerialQueue::Create(pool.get_executor());
  std::atomic<bool> stop{false}, other_ran{false};
  std::atomic<int> turns{0};
  std::function<void()> again = [&] {
    turns.fetch_add(1);
    if (!stop.load()) busy->Post([&] { again(); });
  };
  busy->Post([&] { again(); });
  other->Post([&] { other_ran = true; });
  for (int i = 0; i < 10000 && !other_ran.load(); ++i) std::this_thread::sleep_for(1ms);
  EXPECT_TRUE(other_ran.load());
  stop = true;
  pool.join();
  EXPECT_GT(turns.load(), 0);
}

}  // namespace
}  // namespace mend::server
