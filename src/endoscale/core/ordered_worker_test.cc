#include "endoscale/core/ordered_worker.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <vector>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

TEST(OrderedWorker, RunsTasksInTheirOrder) {
  std::vector<int> ran;  // touched by the worker only, read after Finish
  OrderedWorker worker(2);
  for (int i = 0; i < 50; ++i) {
    worker.Push([&ran, i] {
      if (i % 7 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
      ran.push_back(i);
    });
  }
  worker.Finish();
  ASSERT_EQ(ran.size(), 50u);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(ran[i], i);
}

TEST(OrderedWorker, HoldsTheProducerBackAtCapacity) {
  std::atomic<int> waiting_peak{0}, queued{0};
  std::atomic<bool> release{false};
  OrderedWorker worker(2);
  std::thread producer([&] {
    for (int i = 0; i < 6; ++i) {
      worker.Push([&] {
        while (!release) std::this_thread::sleep_for(std::chrono::microseconds(100));
        --queued;
      });
      waiting_peak = std::max(waiting_peak.load(), ++queued);
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  // One task running (blocked), two waiting: the producer is held at the fourth Push.
  EXPECT_LE(waiting_peak.load(), 3);
  release = true;
  producer.join();
  worker.Finish();
  EXPECT_EQ(queued.load(), 0);
}

TEST(OrderedWorker, ATasksExceptionReachesTheProducerAndStopsLaterTasks) {
  OrderedWorker worker(1);
  std::atomic<int> after{0};
  worker.Push([] { throw std::runtime_error("disk full"); });
  EXPECT_THROW(
      {
        for (int i = 0; i < 100; ++i) {
          worker.Push([&after] { ++after; });
          std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
        worker.Finish();
      },
      std::runtime_error);
  EXPECT_EQ(after.load(), 0);
  EXPECT_THROW(OrderedWorker(0), InputError);
}

}  // namespace
}  // namespace endoscale
