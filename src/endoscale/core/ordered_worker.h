#pragma once

// One background thread that runs tasks in the order they were queued, with at most `capacity`
// waiting: the producer is held back when the consumer falls behind, so memory stays bounded.
// `run` uses it to write frame N's outputs while frame N + 1 is computed.

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <thread>

namespace endoscale {

class OrderedWorker {
 public:
  // capacity >= 1 (InputError otherwise): tasks queued and not yet started.
  explicit OrderedWorker(size_t capacity);
  ~OrderedWorker();  // waits for the queued tasks; an exception of theirs is dropped
  OrderedWorker(const OrderedWorker&) = delete;
  OrderedWorker& operator=(const OrderedWorker&) = delete;

  // Queues `task`, waiting while `capacity` tasks are waiting. When an earlier task has thrown,
  // rethrows that exception here instead (the task is not queued; no later task runs).
  void Push(std::function<void()> task);

  // Waits until every queued task has run; rethrows the first exception a task threw.
  void Finish();

 private:
  void Loop();
  void RethrowIfFailed();

  const size_t capacity_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<std::function<void()>> queue_;
  bool closing_ = false, busy_ = false;
  std::exception_ptr failure_;
  std::thread thread_;  // last: starts after every other member is ready
};

}  // namespace endoscale
