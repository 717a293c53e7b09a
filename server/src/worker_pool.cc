#include "worker_pool.h"

#include <algorithm>
#include <utility>

namespace lanercnn::server {

WorkerPool::WorkerPool(std::string name, int threads, int max_queue,
                       std::function<void()> thread_init)
    : name_(std::move(name)), max_queue_(max_queue), thread_init_(std::move(thread_init)) {
  for (int i = 0; i < std::max(1, threads); ++i) threads_.emplace_back([this] { Loop(); });
}

WorkerPool::~WorkerPool() { Shutdown(); }

bool WorkerPool::TrySubmit(Job job, Clock::time_point expires) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_) return false;
    const int size = static_cast<int>(jobs_.size());
    if (max_queue_ >= 0 && size >= max_queue_) {
      // A full queue still accepts work that an idle thread takes at once.
      const int idle = static_cast<int>(threads_.size()) - running_.load() - size;
      if (idle <= 0) {
        if (size >= 4 * std::max(1, max_queue_)) return false;
        const Clock::time_point now = Clock::now();
        const auto live = std::count_if(jobs_.begin(), jobs_.end(),
                                        [now](const Entry& e) { return e.expires > now; });
        if (live >= max_queue_) return false;
      }
    }
    jobs_.push_back(Entry{std::move(job), expires});
    queued_.store(static_cast<int>(jobs_.size()));
  }
  cv_.notify_one();
  return true;
}

void WorkerPool::Loop() {
  if (thread_init_) thread_init_();
  while (true) {
    Job job;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [this] { return stopping_ || !jobs_.empty(); });
      if (jobs_.empty()) return;  // Stopping and drained.
      job = std::move(jobs_.front().job);
      jobs_.pop_front();
      queued_.store(static_cast<int>(jobs_.size()));
      ++running_;
    }
    job();
    --running_;
  }
}

void WorkerPool::Shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stopping_ && threads_.empty()) return;
    stopping_ = true;
  }
  cv_.notify_all();
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
  threads_.clear();
}

}  // namespace lanercnn::server
