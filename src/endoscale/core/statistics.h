#pragma once

#include <vector>

namespace endoscale {

// Median of `values` (the mean of the two middle values for an even count), by selection in
// O(n). Throws InputError "<what>: ..." when `values` is empty, since no median exists.
double Median(std::vector<double> values, const char* what = "median");

// The q-quantile (0 <= q <= 1) of `values` by nearest rank: the element of rank
// round(q * (n - 1)) in sorted order. Throws InputError for an empty input or q outside [0, 1].
double Quantile(std::vector<double> values, double q, const char* what = "quantile");

}  // namespace endoscale
