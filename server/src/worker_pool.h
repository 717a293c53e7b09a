// WorkerPool: a fixed set of threads running queued jobs, with a bounded
// queue that refuses work instead of growing (the caller answers
// RESOURCE_EXHAUSTED).
//
// A job may carry the time after which its caller no longer wants it (the
// call's deadline). Such a job still runs — it answers DEADLINE_EXCEEDED in
// microseconds — but once expired it no longer counts against the bound, so
// a burst of callers with tiny deadlines cannot turn live calls away. The
// queue never holds more than 4 x the bound in all.
//
// Each thread runs `thread_init` once before its first job: the Predict pool
// uses it to bound the OpenMP team of the engine calls made on that thread
// (omp_set_num_threads is per thread), so N workers x T engine threads never
// oversubscribe the machine. Shutdown() lets queued jobs finish, then joins.
#ifndef LANERCNN_SERVER_SRC_WORKER_POOL_H_
#define LANERCNN_SERVER_SRC_WORKER_POOL_H_

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace lanercnn::server {

class WorkerPool {
 public:
  using Job = std::function<void()>;
  using Clock = std::chrono::steady_clock;
  // `max_queue`: jobs waiting (not running) at most; < 0 means unbounded.
  WorkerPool(std::string name, int threads, int max_queue,
             std::function<void()> thread_init = nullptr);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // False when the queue is full (of jobs not yet expired) or the pool is
  // shut down.
  bool TrySubmit(Job job, Clock::time_point expires = Clock::time_point::max());

  int queued() const { return queued_.load(); }
  int running() const { return running_.load(); }
  int threads() const { return static_cast<int>(threads_.size()); }
  int max_queue() const { return max_queue_; }

  void Shutdown();

 private:
  void Loop();

  std::string name_;
  int max_queue_;
  std::function<void()> thread_init_;
  std::mutex mutex_;
  std::condition_variable cv_;
  struct Entry {
    Job job;
    Clock::time_point expires;
  };
  std::deque<Entry> jobs_;
  bool stopping_ = false;
  std::atomic<int> queued_{0};
  std::atomic<int> running_{0};
  std::vector<std::thread> threads_;
};

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_WORKER_POOL_H_
