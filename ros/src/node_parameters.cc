#include "node_parameters.h"

#include <ros/param.h>

#include <cstdio>
#include <string>
#include <utility>

#include "endoscale/core/errors.h"
#include "endoscale/core/nearest_name.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/geometry/scale_fit.h"
#include "endoscale/run/option_names.h"
#include "endoscale/segmentation/segmenter.h"

namespace endoscale::ros_bridge {
namespace {

const std::vector<std::string>& KnownParameters() {
  static const std::vector<std::string> names = {
      "radius_mm", "weights", "segmenter", "seg_weights", "head", "preset", "size", "fuse_size",
      "normalize", "precision", "threads", "device", "scale_model", "scale_time_constant",
      "max_shaft_disagreement", "map_log_std", "max_depth_mm", "field_stop", "refine_edges",
      "relative_kind", "points_stride", "use_mask", "use_relative_depth", "publish_points",
      "publish_overlay",
      // image_transport reads this one of every node (the transport of the subscribed images)
      "image_transport"};
  return names;
}

// The parameter that sets an options field, for the library's OptionErrors: run's option names,
// and the node's own name for the cloud's stride.
std::string ParameterOfField(const std::string& field) {
  if (field == "RunOptions.ply_stride") return "points_stride";
  return RunOptionName(field);
}

class ParameterReader {
 public:
  explicit ParameterReader(const ros::NodeHandle& node) : node_(node) {}

  // The parameter `name` into `value` when it is set; a value of another type is an error.
  template <typename T>
  void Read(const std::string& name, T& value, const char* expected) const {
    if (!node_.hasParam(name)) return;
    if (!node_.getParam(name, value)) {
      throw InputError("~" + name, std::string("expected ") + expected);
    }
  }

  std::string String(const std::string& name, const std::string& fallback) const {
    std::string value = fallback;
    Read(name, value, "a string");
    return value;
  }
  double Number(const std::string& name, double fallback) const {
    double value = fallback;
    Read(name, value, "a number");
    return value;
  }
  int Integer(const std::string& name, int fallback) const {
    int value = fallback;
    Read(name, value, "an integer");
    return value;
  }
  bool Flag(const std::string& name, bool fallback) const {
    bool value = fallback;
    Read(name, value, "true or false");
    return value;
  }
  // "WxH", e.g. "320x256"; `fallback` when unset.
  cv::Size Size(const std::string& name, cv::Size fallback) const {
    const std::string text = String(name, "");
    if (text.empty()) return fallback;
    int width = 0, height = 0;
    char rest = 0;
    if (std::sscanf(text.c_str(), "%dx%d%c", &width, &height, &rest) != 2 || width <= 0 ||
        height <= 0) {
      throw InputError("~" + name, "'" + text + "' is not WxH with positive sides (e.g. 320x256)");
    }
    return {width, height};
  }

 private:
  const ros::NodeHandle& node_;
};

// Library parse errors name the option as given ("precision: ..."): as the node's parameter.
template <typename F>
auto AsParameter(const std::string& name, F&& parse) {
  try {
    return parse();
  } catch (const InputError& e) {
    std::string message = e.what();
    if (message.rfind(name + ": ", 0) == 0) message = message.substr(name.size() + 2);
    throw InputError("~" + name, message);
  }
}

}  // namespace

std::string NearestParameter(const std::string& name) {
  return NearestName(name, KnownParameters(), 4);
}

NodeParameters ReadNodeParameters(const ros::NodeHandle& private_node) {
  const ParameterReader p(private_node);
  NodeParameters out;
  RunOptions& o = out.run;
  o.frame.pose.radius_mm = p.Number("radius_mm", o.frame.pose.radius_mm);
  o.weights = p.String("weights", "");
  o.segmenter.name = p.String("segmenter", o.segmenter.name);
  o.segmenter.weights = p.String("seg_weights", "");
  o.segmenter.head =
      AsParameter("head", [&] { return ParseSegmentationHead(p.String("head", "parts")); });
  const std::string preset = p.String("preset", "fast");
  if (preset == "paper") {
    o.depth.fuse_size = {480, 384};  // `run --preset paper`
  } else if (preset != "fast") {
    throw InputError("~preset", "'" + preset + "' is not fast or paper");
  }
  o.depth.size = p.Size("size", o.depth.size);
  o.depth.fuse_size = p.Size("fuse_size", o.depth.fuse_size);
  o.model.normalization = AsParameter("normalize", [&] {
    return ParseInputNormalization(p.String("normalize", "monodepth2"), "normalize");
  });
  o.model.threads = p.Integer("threads", o.model.threads);
  o.model.device = p.String("device", o.model.device);
  o.frame.fit.model = AsParameter("scale_model", [&] {
    return ParseScaleModel(p.String("scale_model", "scale"), "scale_model");
  });
  o.model.precision = AsParameter(
      "precision", [&] { return ResolvePrecision(p.String("precision", "auto"), "precision", o); });
  o.tracker.time_constant_frames = p.Number("scale_time_constant", o.tracker.time_constant_frames);
  o.frame.shaft_check.max_log_disagreement =
      p.Number("max_shaft_disagreement", o.frame.shaft_check.max_log_disagreement);
  o.tracker.map_log_std = p.Number("map_log_std", o.tracker.map_log_std);
  o.max_depth_mm = p.Number("max_depth_mm", o.max_depth_mm);
  o.field_stop.enabled = p.Flag("field_stop", o.field_stop.enabled);
  o.refine_edges_on_image = p.Flag("refine_edges", o.refine_edges_on_image);
  o.ply_stride = p.Integer("points_stride", o.ply_stride);
  out.relative_kind = AsParameter("relative_kind", [&] {
    return ParseRelativeDepthKind(p.String("relative_kind", "disparity"), "relative_kind");
  });
  out.use_mask = p.Flag("use_mask", false);
  out.use_relative_depth = p.Flag("use_relative_depth", false);
  out.publish_points = p.Flag("publish_points", true);
  out.publish_overlay = p.Flag("publish_overlay", true);
  if (o.ply_stride < 1) {
    throw InputError("~points_stride", "must be >= 1, got " + std::to_string(o.ply_stride));
  }
  try {
    o.CheckProcessing();
  } catch (const OptionError& e) {
    throw InputError("~" + ParameterOfField(e.field()), e.problem());
  }

  std::vector<std::string> names;
  private_node.getParamNames(names);
  const std::string prefix = private_node.getNamespace() + "/";
  for (const std::string& full : names) {
    if (full.rfind(prefix, 0) != 0) continue;
    const std::string name = full.substr(prefix.size());
    const std::string top = name.substr(0, name.find('/'));
    if (std::find(KnownParameters().begin(), KnownParameters().end(), top) ==
        KnownParameters().end()) {
      out.unknown.push_back(top);
    }
  }
  return out;
}

}  // namespace endoscale::ros_bridge
