// WorkerPool: runs every accepted job, refuses beyond the queue bound, runs
// the per-thread init once per thread, and finishes queued jobs on shutdown.
#include "lanercnn/server/worker_pool.h"

#include <atomic>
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

}  // namespace
}  // namespace lanercnn::server
