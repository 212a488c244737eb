#include "endoscale/core/ordered_worker.h"

#include <utility>

#include "endoscale/core/errors.h"

namespace endoscale {

namespace {

size_t CheckedCapacity(size_t capacity) {
  if (capacity < 1) throw InputError("OrderedWorker", "capacity must be >= 1");
  return capacity;
}

}  // namespace

OrderedWorker::OrderedWorker(size_t capacity)
    : capacity_(CheckedCapacity(capacity)), thread_([this] { Loop(); }) {}

OrderedWorker::~OrderedWorker() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closing_ = true;
  }
  changed_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void OrderedWorker::RethrowIfFailed() {
  if (failure_) std::rethrow_exception(failure_);
}

void OrderedWorker::Push(std::function<void()> task) {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [this] { return failure_ || queue_.size() < capacity_; });
  RethrowIfFailed();
  queue_.push_back(std::move(task));
  lock.unlock();
  changed_.notify_all();
}

void OrderedWorker::Finish() {
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait(lock, [this] { return failure_ || (queue_.empty() && !busy_); });
  RethrowIfFailed();
}

void OrderedWorker::Loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    changed_.wait(lock, [this] { return closing_ || !queue_.empty(); });
    if (queue_.empty() || failure_) {
      if (closing_ || failure_) return;
      continue;
    }
    std::function<void()> task = std::move(queue_.front());
    queue_.pop_front();
    busy_ = true;
    lock.unlock();
    changed_.notify_all();  // room in the queue
    std::exception_ptr error;
    try {
      task();
    } catch (...) {
      error = std::current_exception();
    }
    lock.lock();
    busy_ = false;
    if (error) {
      failure_ = error;
      queue_.clear();  // later tasks depend on this one's outputs: none runs
    }
    changed_.notify_all();
  }
}

}  // namespace endoscale
