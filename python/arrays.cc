#include "arrays.h"

#include <string>

namespace endoscale::python {
namespace {

std::string DtypeName(const py::array& array) { return py::str(array.dtype()).cast<std::string>(); }

std::string ShapeText(const py::array& array) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < array.ndim(); ++i) {
    if (i) s += ", ";
    s += std::to_string(array.shape(i));
  }
  return s + (array.ndim() == 1 ? ",)" : ")");
}

// The (H, W[, C]) array of element size `elem` as a Mat of `depth`, after the shape checks.
cv::Mat View(const py::array& array, const char* name, int depth, int channels,
             const char* expected_shape) {
  const bool shape_ok =
      (channels == 1 && array.ndim() == 2) ||
      (channels == 3 && array.ndim() == 3 && array.shape(2) == 3) ||
      (channels == 0 && (array.ndim() == 2 || (array.ndim() == 3 && array.shape(2) == 3)));
  if (!shape_ok) {
    throw py::value_error(std::string(name) + ": shape " + ShapeText(array) + ", expected " +
                          expected_shape);
  }
  if (array.shape(0) == 0 || array.shape(1) == 0) {
    throw py::value_error(std::string(name) + ": is empty, shape " + ShapeText(array));
  }
  const int ch = array.ndim() == 3 ? 3 : 1;
  const py::ssize_t elem = array.itemsize();
  // A Mat's rows may have any step, but its pixels and channels must be packed.
  const bool packed = (ch == 1 || array.strides(2) == elem) && array.strides(1) == elem * ch &&
                      array.strides(0) >= elem * ch * array.shape(1);
  if (!packed) {
    throw py::value_error(std::string(name) +
                          ": its pixels are not contiguous in memory (a reversed or strided "
                          "view); pass np.ascontiguousarray(" +
                          name + ")");
  }
  return cv::Mat(static_cast<int>(array.shape(0)), static_cast<int>(array.shape(1)),
                 CV_MAKETYPE(depth, ch), const_cast<void*>(array.data()),
                 static_cast<size_t>(array.strides(0)));
}

}  // namespace

cv::Mat ViewUint8(const py::array& array, const char* name, int channels) {
  const char* shape = channels == 1   ? "(H, W)"
                      : channels == 3 ? "(H, W, 3)"
                                      : "(H, W) or (H, W, 3)";
  if (!py::isinstance<py::array_t<uint8_t>>(array)) {
    throw py::type_error(std::string(name) + ": dtype " + DtypeName(array) + ", expected uint8 " +
                         shape);
  }
  return View(array, name, CV_8U, channels, shape);
}

cv::Mat MaskFromArray(const py::array& array, const char* name) {
  if (py::isinstance<py::array_t<bool>>(array)) {
    const cv::Mat as_bytes = View(array, name, CV_8U, 1, "(H, W)");
    cv::Mat mask;
    cv::compare(as_bytes, 0, mask, cv::CMP_NE);  // 0 / 255
    return mask;
  }
  return ViewUint8(array, name, 1);
}

cv::Mat ViewFloat32(const py::array& array, const char* name) {
  if (!py::isinstance<py::array_t<float>>(array)) {
    std::string hint;
    if (py::isinstance<py::array_t<double>>(array)) {
      hint = " (pass " + std::string(name) + ".astype(np.float32))";
    }
    throw py::type_error(std::string(name) + ": dtype " + DtypeName(array) +
                         ", expected float32 (H, W)" + hint);
  }
  return View(array, name, CV_32F, 1, "(H, W)");
}

cv::Mat FloatMapFromArray(const py::array& array, const char* name) {
  if (py::isinstance<py::array_t<double>>(array)) {
    cv::Mat as_float;
    View(array, name, CV_64F, 1, "(H, W)").convertTo(as_float, CV_32F);
    return as_float;
  }
  if (!py::isinstance<py::array_t<float>>(array)) {
    throw py::type_error(std::string(name) + ": dtype " + DtypeName(array) +
                         ", expected float32 or float64 (H, W)");
  }
  return View(array, name, CV_32F, 1, "(H, W)");
}

py::array ToArray(cv::Mat mat) {
  if (!mat.isContinuous()) mat = mat.clone();
  py::dtype dtype;
  switch (mat.depth()) {
    case CV_8U:
      dtype = py::dtype::of<uint8_t>();
      break;
    case CV_32F:
      dtype = py::dtype::of<float>();
      break;
    case CV_64F:
      dtype = py::dtype::of<double>();
      break;
    default:
      throw std::logic_error("ToArray: unsupported Mat depth " + std::to_string(mat.depth()));
  }
  const py::ssize_t elem = static_cast<py::ssize_t>(mat.elemSize1());
  const py::ssize_t channels = mat.channels();
  std::vector<py::ssize_t> shape = {mat.rows, mat.cols};
  std::vector<py::ssize_t> strides = {static_cast<py::ssize_t>(mat.step[0]), elem * channels};
  if (channels > 1) {
    shape.push_back(channels);
    strides.push_back(elem);
  }
  auto* owner = new cv::Mat(std::move(mat));
  py::capsule base(owner, [](void* p) { delete static_cast<cv::Mat*>(p); });
  return py::array(dtype, shape, strides, owner->data, base);
}

}  // namespace endoscale::python
