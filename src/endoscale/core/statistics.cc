#include "endoscale/core/statistics.h"

#include <algorithm>
#include <string>

#include "endoscale/core/errors.h"

namespace endoscale {

double Median(std::vector<double> values, const char* what) {
  if (values.empty()) throw InputError(what, "median of no values");
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  if (values.size() % 2 == 1) return values[mid];
  const double upper = values[mid];
  const double lower = *std::max_element(values.begin(), values.begin() + mid);
  return 0.5 * (lower + upper);
}

double Quantile(std::vector<double> values, double q, const char* what) {
  if (values.empty()) throw InputError(what, "quantile of no values");
  if (!(q >= 0 && q <= 1)) throw InputError(what, "q must lie in [0, 1], got " + std::to_string(q));
  const size_t k = static_cast<size_t>(q * static_cast<double>(values.size() - 1) + 0.5);
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

}  // namespace endoscale
