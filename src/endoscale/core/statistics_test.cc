#include "endoscale/core/statistics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

TEST(Median, OddAndEvenCounts) {
  EXPECT_DOUBLE_EQ(Median({3, 1, 2}), 2);
  EXPECT_DOUBLE_EQ(Median({4, 1, 3, 2}), 2.5);
  EXPECT_DOUBLE_EQ(Median({7}), 7);
}

TEST(Median, EqualsSortedMiddleOnRandomInputs) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-10, 10);
  for (int n = 1; n < 40; ++n) {
    std::vector<double> v(n);
    for (double& x : v) x = u(rng);
    std::vector<double> sorted = v;
    std::sort(sorted.begin(), sorted.end());
    const double expected = n % 2 ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
    EXPECT_DOUBLE_EQ(Median(v), expected) << n;
  }
}

TEST(Quantile, NearestRank) {
  const std::vector<double> v = {5, 1, 4, 2, 3};
  EXPECT_DOUBLE_EQ(Quantile(v, 0), 1);
  EXPECT_DOUBLE_EQ(Quantile(v, 1), 5);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.5), 3);
  EXPECT_DOUBLE_EQ(Quantile(v, 0.25), 2);
}

TEST(Statistics, RejectsEmptyInputAndBadQuantile) {
  EXPECT_THROW(Median({}), InputError);
  EXPECT_THROW(Quantile({}, 0.5), InputError);
  EXPECT_THROW(Quantile({1, 2}, 1.5), InputError);
  EXPECT_THROW(Quantile({1, 2}, std::nan("")), InputError);
}

}  // namespace
}  // namespace endoscale
