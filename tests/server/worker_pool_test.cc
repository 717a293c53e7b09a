// WorkerPool: runs every accepted job, refuses beyond the queue bound, runs
// the per-thread init once per thread, and finishes queued jobs on shutdown.
#include "worker_pool.h"

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <set>
#include <thread>

#include "gtest/gtest.h"

namespace lanercnn::server {
namespace {

TEST(WorkerPool, RunsEveryJobAndInitsEachThread) {
  std::atomic<int> inits{0}, done{0};
  {
    WorkerPool pool("t", 3, -1, [&] { ++inits; });
    for (int i = 0; i < 100; ++i) ASSERT_TRUE(pool.TrySubmit([&] { ++done; }));
    pool.Shutdown();
    EXPECT_FALSE(pool.TrySubmit([] {}));
  }
  EXPECT_EQ(done.load(), 100);
  EXPECT_EQ(inits.load(), 3);
}

TEST(WorkerPool, ABoundedQueueRefusesWhenFull) {
  std::mutex m;
  std::condition_variable cv;
  bool release = false;
  std::atomic<int> started{0};
  WorkerPool pool("t", 1, 2);
  auto blocker = [&] {
    ++started;
    std::unique_lock<std::mutex> lock(m);
    cv.wait(lock, [&] { return release; });
  };
  ASSERT_TRUE(pool.TrySubmit(blocker));
  while (started.load() == 0) std::this_thread::yield();  // The worker holds it.
  EXPECT_TRUE(pool.TrySubmit(blocker));
  EXPECT_TRUE(pool.TrySubmit(blocker));
  EXPECT_EQ(pool.queued(), 2);
  EXPECT_FALSE(pool.TrySubmit(blocker));  // Queue of 2 is full.
  {
    std::lock_guard<std::mutex> lock(m);
    release = true;
  }
  cv.notify_all();
  pool.Shutdown();
  EXPECT_EQ(started.load(), 3);
}

TEST(WorkerPool, AZeroQueueStillFeedsIdleThreads) {
  std::atomic<int> done{0};
  WorkerPool pool("t", 2, 0);
  // With nothing running, a job goes straight to an idle thread.
  ASSERT_TRUE(pool.TrySubmit([&] { ++done; }));
  pool.Shutdown();
  EXPECT_EQ(done.load(), 1);
}

// A pool of one thread held by a blocker until `Release`.
class HeldPool {
 public:
  explicit HeldPool(int max_queue) : pool_("t", 1, max_queue) {
    EXPECT_TRUE(pool_.TrySubmit([this] {
      ++started_;
      std::unique_lock<std::mutex> lock(m_);
      cv_.wait(lock, [this] { return release_; });
    }));
    while (started_.load() == 0) std::this_thread::yield();
  }
  WorkerPool& pool() { return pool_; }
  void Release() {
    {
      std::lock_guard<std::mutex> lock(m_);
      release_ = true;
    }
    cv_.notify_all();
    pool_.Shutdown();
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  bool release_ = false;
  std::atomic<int> started_{0};
  WorkerPool pool_;
};

TEST(WorkerPool, ExpiredJobsStillRunButNoLongerFillTheQueue) {
  const auto past = WorkerPool::Clock::now() - std::chrono::seconds(1);
  const auto future = WorkerPool::Clock::now() + std::chrono::hours(1);
  std::atomic<int> done{0};
  auto count = [&] { ++done; };
  {
    HeldPool held(2);
    WorkerPool& pool = held.pool();
    EXPECT_TRUE(pool.TrySubmit(count, past));
    EXPECT_TRUE(pool.TrySubmit(count, past));
    // Two queued, both expired: live calls are still admitted, up to the bound.
    EXPECT_TRUE(pool.TrySubmit(count, future));
    EXPECT_TRUE(pool.TrySubmit(count));
    EXPECT_FALSE(pool.TrySubmit(count, future));  // Two live ones wait: full.
    EXPECT_EQ(pool.queued(), 4);
    held.Release();
  }
  EXPECT_EQ(done.load(), 4);  // Every accepted job ran, the expired ones too.
  {
    // The hard cap: 4 x the bound in all, expired or not.
    HeldPool held(2);
    for (int i = 0; i < 8; ++i) EXPECT_TRUE(held.pool().TrySubmit(count, past));
    EXPECT_FALSE(held.pool().TrySubmit(count, past));
    EXPECT_FALSE(held.pool().TrySubmit(count));
    held.Release();
  }
  EXPECT_EQ(done.load(), 12);
}

}  // namespace
}  // namespace lanercnn::server
