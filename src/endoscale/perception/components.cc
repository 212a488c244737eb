#include "endoscale/perception/components.h"

#include "endoscale/core/errors.h"

namespace endoscale {

std::vector<int> ComponentAreas(const cv::Mat& labels, int num_labels) {
  ENDOSCALE_CHECK(labels.type() == CV_32S && num_labels >= 1,
                  "ComponentAreas: CV_32S labels expected");
  std::vector<int> area(num_labels, 0);
  const int rows = labels.rows, cols = labels.cols;
  if (cols == 0) return area;
  for (int v = 0; v < rows; ++v) {
    const int* l = labels.ptr<int>(v);
    int run_label = l[0], run = 0;
    for (int u = 0; u < cols; ++u) {
      if (l[u] != run_label) {
        area[run_label] += run;
        run_label = l[u];
        run = 0;
      }
      ++run;
    }
    area[run_label] += run;
  }
  return area;
}

}  // namespace endoscale
