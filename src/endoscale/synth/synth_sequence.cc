#include "endoscale/synth/synth_sequence.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>

#include "endoscale/core/errors.h"
#include "endoscale/synth/psm_meshes.h"

namespace endoscale {
namespace {

double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// Independent streams for the parts of a sequence, so that changing how one part is drawn
// leaves the others as they were.
std::mt19937_64 Stream(uint64_t seed, uint64_t part) {
  std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32),
                    static_cast<uint32_t>(part)};
  return std::mt19937_64(seq);
}

Camera RandomCamera(const SynthSequenceOptions& o, uint64_t seed) {
  std::mt19937_64 rng = Stream(seed, 1);
  CameraParams p;
  p.width = o.width;
  p.height = o.height;
  p.fx = p.fy = Uniform(rng, o.focal_min, o.focal_max) * o.width;
  p.cx = (o.width - 1) / 2.0 + Uniform(rng, -0.02, 0.02) * o.width;
  p.cy = (o.height - 1) / 2.0 + Uniform(rng, -0.02, 0.02) * o.height;
  p.model = DistortionModel::kNone;
  if (o.distortion == SynthDistortion::kRandom) {
    const double k1 = Uniform(rng, -0.30, -0.05);
    p.model = DistortionModel::kPlumbBob;
    p.coeffs = {k1, 0.9 * k1 * k1, 0, 0, 0};  // k2 > 0 keeps the radial map monotonic
  } else if (o.distortion == SynthDistortion::kFixed) {
    p.model = DistortionModel::kPlumbBob;
    p.coeffs = o.distortion_coefficients;
    while (p.coeffs.size() < 5) p.coeffs.push_back(0);
  }
  return Camera(p, "synthetic camera");
}

Appearance RandomAppearance(const SynthSequenceOptions& o, std::mt19937_64& rng) {
  Appearance a;
  a.light_gain = Uniform(rng, 0.8, 1.15);
  a.tissue_specular = Uniform(rng, 0.15, 0.8);
  a.tissue_shininess = Uniform(rng, 15, 90);
  a.bump_strength = Uniform(rng, 0.5, 3.0);
  const double shaft = Uniform(rng, 0.02, 0.3);  // black-coated to bare steel
  a.shaft_albedo =
      Eigen::Vector3d(shaft, shaft * Uniform(rng, 0.97, 1.03), shaft * Uniform(rng, 0.95, 1.02));
  const double metal = Uniform(rng, 0.15, 0.45);
  a.wrist_albedo = Eigen::Vector3d::Constant(metal);
  a.jaw_albedo = Eigen::Vector3d::Constant(std::min(0.8, metal * Uniform(rng, 0.9, 1.3)));
  a.metal_specular = Uniform(rng, 0.3, 1.0);
  a.metal_shininess = Uniform(rng, 25, 120);
  a.vignetting = Uniform(rng, 0.2, 0.6);
  a.field_stop = Uniform(rng, 0, 1) < o.field_stop_probability ? Uniform(rng, 0.85, 1.0) : 0;
  a.blur_sigma_px = Uniform(rng, 0.4, 1.0);
  a.read_noise = Uniform(rng, 0.5, 3.0);
  a.shot_noise = Uniform(rng, 0.2, 1.0);
  a.smoke_density = Uniform(rng, 0, 1) < o.smoke_probability ? Uniform(rng, 0.1, 0.55) : 0;
  a.motion_blur_samples = Uniform(rng, 0, 1) < o.motion_blur_probability ? 3 : 1;
  return a;
}

Eigen::Vector3d RandomVector(std::mt19937_64& rng, double max_norm) {
  std::normal_distribution<double> normal;
  const Eigen::Vector3d v(normal(rng), normal(rng), normal(rng));
  return v.normalized() * Uniform(rng, 0.3, 1.0) * max_norm;
}

}  // namespace

double DistalLengthMm(double radius_mm) { return kPsmDistalMm * radius_mm / kPsmShaftRadiusMm; }

void SynthSequenceOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& what) {
    throw InputError("synth options: " + field, what);
  };
  if (width < 64 || height < 64 || width > 8192 || height > 8192) {
    fail("size", std::to_string(width) + "x" + std::to_string(height) +
                     ": each side must be in [64, 8192]");
  }
  if (!(radius_mm > 0.5 && radius_mm <= 10)) fail("radius_mm", "must be in (0.5, 10] mm");
  if (min_instruments < 0 || max_instruments > 3 || min_instruments > max_instruments) {
    fail("instruments", "need 0 <= min <= max <= 3");
  }
  if (!(focal_min > 0.2 && focal_max >= focal_min && focal_max < 5)) {
    fail("focal", "need 0.2 < focal_min <= focal_max < 5 (fraction of the width)");
  }
  if (distortion == SynthDistortion::kFixed &&
      (distortion_coefficients.size() < 4 || distortion_coefficients.size() > 5)) {
    fail("distortion", "fixed distortion needs k1,k2,p1,p2[,k3]");
  }
  for (double p : {smoke_probability, field_stop_probability, motion_blur_probability}) {
    if (!(p >= 0 && p <= 1)) fail("probability", "probabilities must be in [0, 1]");
  }
  if (max_tubes < 0 || max_tubes > 8) fail("max_tubes", "must be in [0, 8]");
  if (!(camera_speed >= 0 && camera_speed <= 10 && instrument_speed >= 0 &&
        instrument_speed <= 10)) {
    fail("speed", "speeds must be in [0, 10]");
  }
}

void SetHorizontalFieldOfView(SynthSequenceOptions& options, double min_deg, double max_deg,
                              const std::string& what) {
  if (!(min_deg >= 10 && min_deg <= max_deg && max_deg <= 150)) {
    std::ostringstream range;
    range << min_deg << ", " << max_deg << ": need 10 <= min <= max <= 150 degrees";
    throw InputError(what, range.str());
  }
  auto focal = [](double hfov_deg) { return 0.5 / std::tan(0.5 * hfov_deg * M_PI / 180); };
  options.focal_min = focal(max_deg);  // the wider view, the shorter focal length
  options.focal_max = focal(min_deg);
}

std::string ToString(SynthCameraMotion motion) {
  return motion == SynthCameraMotion::kPort ? "port" : "wander";
}

SynthLook ParseSynthLook(const std::string& name, const std::string& what) {
  if (name == "classic") return SynthLook::kClassic;
  if (name == "surgical") return SynthLook::kSurgical;
  throw InputError(what, "'" + name + "': expected classic or surgical");
}

SynthCameraMotion ParseSynthCameraMotion(const std::string& name, const std::string& what) {
  if (name == "wander") return SynthCameraMotion::kWander;
  if (name == "port") return SynthCameraMotion::kPort;
  throw InputError(what, "'" + name + "': expected wander or port");
}

Eigen::Vector3d SynthSequence::Oscillation::At(double t) const {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < amplitude.size(); ++k) {
    sum += amplitude[k] * std::sin(2 * M_PI * t / period[k] + phase[k]);
  }
  return sum;
}

SynthSequence::SynthSequence(const SynthSequenceOptions& options, uint64_t seed)
    : seed_(seed), options_((options.Check(), options)), camera_(RandomCamera(options, seed)) {
  std::mt19937_64 scene_rng = Stream(seed, 2);
  cavity_ = RandomCavity(scene_rng);
  // The surgical look draws from streams of its own: the classic parts stay as they were.
  const bool surgical = options_.look == SynthLook::kSurgical;
  std::mt19937_64 texture_rng = Stream(seed, 3), organ_rng = Stream(seed, 6);
  texture_ = RandomTissueTexture(texture_rng, 2048, 1024, surgical ? &organ_rng : nullptr);
  if (options_.max_tubes > 0) {  // before the instruments, which are placed near the wall
    std::mt19937_64 tube_rng = Stream(seed, 8);
    AddRandomTubes(tube_rng, options_.max_tubes, cavity_);
    PaintTubes(cavity_, tube_rng, texture_);
  }
  std::mt19937_64 look_rng = Stream(seed, 4);
  appearance_ = RandomAppearance(options_, look_rng);
  if (surgical) {
    std::mt19937_64 shaft_rng = Stream(seed, 7);
    for (int i = 0; i < 3; ++i) appearance_.shafts.push_back(RandomShaftLook(shaft_rng));
    const double letterbox_draw = Uniform(shaft_rng, 0, 1);
    const double width = Uniform(shaft_rng, 0.6, 0.9), level = Uniform(shaft_rng, 0, 20);
    if (appearance_.field_stop <= 0 && letterbox_draw < 0.25) {
      appearance_.letterbox = width;
      appearance_.letterbox_level = level;
    }
  }

  std::mt19937_64 rng = Stream(seed, 5);
  auto oscillation = [&](int terms, double max_amplitude, double min_period, double max_period) {
    Oscillation o;
    for (int k = 0; k < terms; ++k) {
      o.amplitude.push_back(RandomVector(rng, max_amplitude));
      o.period.push_back(Uniform(rng, min_period, max_period));
      o.phase.push_back(Uniform(rng, 0, 2 * M_PI));
    }
    return o;
  };
  // The endoscope: near the cavity's centre, looking at the far wall, wandering smoothly
  // (about 0.5-1.5 mm and 0.5-1 degree a frame at speed 1).
  const double cz = cavity_.radii.z();
  camera_centre0_ =
      Eigen::Vector3d(Uniform(rng, -8, 8), Uniform(rng, -8, 8), Uniform(rng, -0.1, 0.2) * cz);
  camera_target0_ = Eigen::Vector3d(Uniform(rng, -20, 20), Uniform(rng, -15, 15), cz);
  // camera_speed scales the time along this path (WorldFromCam), not its extent: a faster
  // endoscope still stays inside the cavity.
  camera_centre_motion_ = oscillation(3, 10, 50, 150);
  camera_target_motion_ = oscillation(2, 20, 60, 180);
  camera_roll_motion_ = oscillation(1, 0.3, 80, 200);
  camera_roll0_ = Uniform(rng, -M_PI, M_PI);
  if (options_.camera_motion == SynthCameraMotion::kPort) {
    // The port is where the line from the gaze through the starting centre meets the wall
    // behind the camera; the camera slides along its axis by up to 8 mm, slowly (drawn only
    // here, so that kWander's sequences stay what they were).
    const Eigen::Vector3d back = (camera_centre0_ - camera_target0_).normalized();
    insertion0_mm_ = cavity_.DistanceToWall(camera_centre0_, back);
    port_world_ = camera_centre0_ + insertion0_mm_ * back;
    insertion_motion_ = oscillation(1, std::min(8.0, 0.3 * insertion0_mm_), 120, 240);
  }

  // Instruments: each from its own image border, jaws a few mm off the wall at frame 0.
  const int count = static_cast<int>(
      std::uniform_int_distribution<int>(options_.min_instruments, options_.max_instruments)(rng));
  std::vector<double> sides = {0, M_PI, M_PI / 2, -M_PI / 2};  // right, left, bottom, top
  std::shuffle(sides.begin(), sides.end(), rng);
  const Eigen::Isometry3d world_from_cam0 = WorldFromCam(0);
  const Eigen::Matrix3d K_inv = camera_.K().inverse();
  const double width = options_.width, height = options_.height;
  const Eigen::Isometry3d cam0_from_world = world_from_cam0.inverse();
  auto in_view = [&](const Eigen::Vector3d& p_world, double margin) {
    const Eigen::Vector3d p = cam0_from_world * p_world;
    if (p.z() <= 1) return false;
    const Eigen::Vector3d uv = camera_.K() * (p / p.z());
    return uv.x() >= margin * width && uv.x() <= (1 - margin) * width &&
           uv.y() >= margin * height && uv.y() <= (1 - margin) * height;
  };
  for (int i = 0; i < count; ++i) {
    InstrumentPath path, best;
    double best_score = -1e9;
    // Draws until the shaft's tip is in view, its port out of view and the tool a few
    // centimetres away, as in surgery; when no draw does it all (a camera close to the wall),
    // the draw that comes nearest.
    for (int attempt = 0; attempt < 100; ++attempt) {
      // The shaft runs from the jaws towards its border (azimuth, in the image) and towards
      // the camera (elevation out of the image plane), as through a port beside the endoscope.
      const double azimuth = sides[i] + Uniform(rng, -0.4, 0.4);
      const double elevation = Uniform(rng, 10, 45) * M_PI / 180;
      const Eigen::Vector2d toward_border(std::cos(azimuth), std::sin(azimuth));
      const Eigen::Vector2d across(-toward_border.y(), toward_border.x());
      // Jaws on the far side of the centre from the entry border: the tool crosses the view.
      Eigen::Vector2d px = Eigen::Vector2d(width / 2, height / 2) -
                           Uniform(rng, 0.0, 0.2) * width * toward_border +
                           Uniform(rng, -0.15, 0.15) * height * across;
      px = px.cwiseMax(Eigen::Vector2d(0.2 * width, 0.2 * height))
               .cwiseMin(Eigen::Vector2d(0.8 * width, 0.8 * height));
      const Eigen::Vector3d ray_world =
          (world_from_cam0.linear() * (K_inv * px.homogeneous())).normalized();
      const Eigen::Vector3d origin = world_from_cam0.translation();
      const double wall = cavity_.DistanceToWall(origin, ray_world);
      // A few mm off the wall, at least 35 mm away when the wall allows (never beyond it).
      double jaw_distance = wall - Uniform(rng, 3, 10);
      if (jaw_distance < 35) jaw_distance = std::min(35.0, 0.9 * wall);
      path.jaw_end_world = origin + jaw_distance * ray_world;
      const Eigen::Vector3d axis_cam(std::cos(elevation) * toward_border.x(),
                                     std::cos(elevation) * toward_border.y(), -std::sin(elevation));
      const Eigen::Vector3d axis_world = world_from_cam0.linear() * axis_cam;
      // The port (the remote centre of motion) is where the axis crosses the cavity's wall.
      path.trocar_world =
          path.jaw_end_world + cavity_.DistanceToWall(path.jaw_end_world, axis_world) * axis_world;
      const Eigen::Vector3d tip_world =
          path.jaw_end_world + DistalLengthMm(options_.radius_mm) * axis_world;
      const double tip_depth = (cam0_from_world * tip_world).z();
      const double score = (in_view(tip_world, 0.1) ? 100 : 0) +
                           (in_view(path.trocar_world, -0.05) ? 0 : 50) + std::min(tip_depth, 35.0);
      if (score > best_score) {
        best_score = score;
        best = path;
      }
      if (score >= 185) break;  // all three: tip in view, port out of view, tip >= 35 mm away
    }
    path = best;
    const double si = options_.instrument_speed;
    path.jaw_end_motion = oscillation(2, 4 * si, 30, 90);
    path.roll_motion = oscillation(1, 0.6 * si, 40, 120);
    path.opening_motion = oscillation(1, 1.0, 20, 60);
    path.roll0 = Uniform(rng, -M_PI, M_PI);
    instruments_.push_back(path);
  }
}

Eigen::Isometry3d SynthSequence::WorldFromCam(double frame) const {
  const double t = options_.camera_speed * frame;
  const Eigen::Vector3d target = camera_target0_ + camera_target_motion_.At(t);
  const double roll = camera_roll0_ + camera_roll_motion_.At(t).x();
  Eigen::Vector3d centre, z;
  if (port_world_) {  // on the line from the port to the gaze
    z = (target - *port_world_).normalized();
    centre = *port_world_ + (insertion0_mm_ + insertion_motion_.At(t).x()) * z;
  } else {
    centre = camera_centre0_ + camera_centre_motion_.At(t);
    z = (target - centre).normalized();
  }
  const Eigen::Vector3d y_ref(std::sin(roll), std::cos(roll), 0);
  Eigen::Vector3d x = y_ref.cross(z);
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitX().cross(z);  // looking along the roll axis
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Isometry3d world_from_cam = Eigen::Isometry3d::Identity();
  world_from_cam.linear() << x, y, z;
  world_from_cam.translation() = centre;
  return world_from_cam;
}

SynthFrameState SynthSequence::State(double t) const {
  SynthFrameState state;
  state.world_from_cam = WorldFromCam(t);
  const Eigen::Isometry3d cam_from_world = state.world_from_cam.inverse();
  for (size_t i = 0; i < instruments_.size(); ++i) {
    const InstrumentPath& path = instruments_[i];
    const Eigen::Vector3d jaw_end = path.jaw_end_world + path.jaw_end_motion.At(t);
    const Eigen::Vector3d axis_world = (path.trocar_world - jaw_end).normalized();
    SynthInstrument instrument;
    instrument.id = static_cast<int>(i);
    instrument.radius_mm = options_.radius_mm;
    instrument.axis_direction_cam = cam_from_world.linear() * axis_world;
    instrument.tip_cam =
        cam_from_world * (jaw_end + DistalLengthMm(options_.radius_mm) * axis_world);
    instrument.roll_rad = path.roll0 + path.roll_motion.At(t).x();
    instrument.jaw_opening_rad = std::clamp(0.45 + 0.45 * path.opening_motion.At(t).x(), 0.0, 0.9);
    state.instruments.push_back(instrument);
  }
  return state;
}

}  // namespace endoscale
