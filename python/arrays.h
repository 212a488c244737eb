#pragma once

// NumPy arrays <-> cv::Mat for the Python module. Inputs are viewed, not copied, where their
// layout allows (rows may be strided: a crop is taken as it is); outputs own their memory (the
// Mat is kept alive by the array's base object), so nothing is copied either way.

#include <pybind11/numpy.h>

#include <opencv2/core.hpp>

namespace endoscale::python {

namespace py = pybind11;

// A view of `array`, the argument `name`, as an 8-bit image: (H, W) for channels == 1,
// (H, W, 3) for channels == 3, either for channels == 0. Throws py::type_error for another
// dtype, py::value_error for another shape, an empty array, or pixels that are not contiguous
// within a row (a channel-reversed or column-strided view: the message says to pass
// np.ascontiguousarray(name)).
cv::Mat ViewUint8(const py::array& array, const char* name, int channels);

// A mask: an (H, W) uint8 array (labels or binary, viewed as ViewUint8), or a bool array,
// converted to 0 / 255 (a copy).
cv::Mat MaskFromArray(const py::array& array, const char* name);

// A view of an (H, W) float32 array; throws as ViewUint8 (a float64 array is refused: the
// message says to pass name.astype(np.float32)).
cv::Mat ViewFloat32(const py::array& array, const char* name);

// An (H, W) float32 or float64 array as float32 (float64 is converted: a copy).
cv::Mat FloatMapFromArray(const py::array& array, const char* name);

// `mat` (CV_8U, CV_32F or CV_64F; 1 or more channels) as an array that owns it: (H, W) or
// (H, W, channels). A Mat that is not continuous is cloned first.
py::array ToArray(cv::Mat mat);

}  // namespace endoscale::python
