#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "endoscale/core/camera.h"
#include "endoscale/synth/shaft_look.h"
#include "endoscale/synth/tissue.h"

namespace endoscale {

// How one sequence looks: drawn at random per sequence (domain randomisation), so that a
// network trained on the renderer does not learn one look. Radiometric values are linear.
struct Appearance {
  double light_gain = 1.0;       // exposure relative to the auto-exposure of frame 0
  double tissue_specular = 0.4;  // wet tissue: Blinn-Phong highlight strength and exponent
  double tissue_shininess = 40;
  double bump_strength = 0.02;  // how much the fine bumps tilt the tissue normal
  Eigen::Vector3d shaft_albedo = Eigen::Vector3d::Constant(0.2);  // BGR: black to grey metal
  Eigen::Vector3d wrist_albedo = Eigen::Vector3d::Constant(0.45);
  Eigen::Vector3d jaw_albedo = Eigen::Vector3d::Constant(0.55);
  double metal_specular = 1.0, metal_shininess = 60;
  double vignetting = 0.4;  // relative fall-off at the image corners
  double field_stop = 0;    // 0: none; else the lit circle's radius / half-diagonal
  // 0: none; else a recording's side bars: the lit band's width / the image's width, the bars
  // a constant grey level (no noise), as a video padded to 16:9 has.
  double letterbox = 0, letterbox_level = 0;
  double blur_sigma_px = 0.6;   // optics and anti-aliasing
  double read_noise = 1.5;      // grey levels (0-255)
  double shot_noise = 0.6;      // grey levels at a grey level of 1, grows with sqrt(level)
  double smoke_density = 0;     // 0: no smoke; up to ~0.6: dense
  int motion_blur_samples = 1;  // 1: no motion blur; else sub-frames over one frame's motion
  // SynthLook::kSurgical: one look per instrument (by id), which replaces shaft_albedo and the
  // metal's specular on its shaft. Empty under kClassic.
  std::vector<ShaftLook> shafts;
};

// Ground truth of one instrument in one frame, camera frame of docs/DESIGN.md, mm. The tip is the
// distal end of the cylindrical shaft, on its axis (where the wrist starts); axis_direction
// points from the tip back along the shaft. The wrist and jaws extend beyond the tip.
struct SynthInstrument {
  int id = 0;
  Eigen::Vector3d tip_cam = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_direction_cam = Eigen::Vector3d::UnitZ();
  double radius_mm = 4.5;
  double roll_rad = 0;         // rotation of the wrist about the axis
  double jaw_opening_rad = 0;  // angle between the jaws
};

struct SynthFrameState {
  Eigen::Isometry3d world_from_cam = Eigen::Isometry3d::Identity();
  std::vector<SynthInstrument> instruments;
};

enum class SynthDistortion { kNone, kRandom, kFixed };

// How the endoscope moves.
enum class SynthCameraMotion {
  kWander,  // its centre and its gaze wander smoothly near the cavity's centre
  // As a laparoscope through its port: the camera pivots about a fixed point on the cavity's
  // wall behind it (its optical axis always passes through the port), rolls slowly, and slides
  // in and out along its axis (a slow zoom).
  kPort,
};
// "wander", "port"; and back (throws InputError naming `what` for another name).
std::string ToString(SynthCameraMotion motion);
SynthCameraMotion ParseSynthCameraMotion(const std::string& name, const std::string& what);

// What the scenes are made of.
enum class SynthLook {
  kClassic,  // grey-to-black metal shafts on pink-red tissue (the look results/ was made with)
  // Closer to surgery: shafts of black, grey or white plastic or bare metal, some with sleeves
  // of another finish, printed marks and wear (ShaftLook); tissue with dark organ lobes (liver)
  // and blood; a quarter of the views without a circular field stop letterboxed.
  kSurgical,
};
// "classic" or "surgical" (throws InputError naming `what` for another name).
SynthLook ParseSynthLook(const std::string& name, const std::string& what);

struct SynthSequenceOptions {
  int width = 640, height = 512;
  double radius_mm = 4.5;  // shaft radius of every instrument
  int min_instruments = 1, max_instruments = 3;
  double focal_min = 0.65, focal_max = 0.90;              // fx = fy as a fraction of the width
  SynthDistortion distortion = SynthDistortion::kRandom;  // random: k1 in [-0.30, -0.05]
  std::vector<double> distortion_coefficients;            // kFixed: k1, k2, p1, p2[, k3]
  double smoke_probability = 0.25;
  double field_stop_probability = 0.3;
  double motion_blur_probability = 0;  // motion blur costs 3 renders a frame
  SynthCameraMotion camera_motion = SynthCameraMotion::kWander;
  SynthLook look = SynthLook::kClassic;
  // Tubular structures on the wall (CavityModel::Tube: vessels, loops of bowel): 0 to
  // max_tubes per sequence, drawn from a stream of their own (0: none, the scenes as before).
  int max_tubes = 0;
  double camera_speed = 1.0;      // scales how fast the endoscope moves along its path (0: still)
  double instrument_speed = 1.0;  // scales the instruments' motion amplitudes
  void Check() const;             // throws InputError naming the field
};

// Sets focal_min and focal_max so that the camera's horizontal field of view,
//   hfov = 2 atan(width / (2 fx)),
// is drawn between min_deg and max_deg (uniformly in focal length, as by default). The default
// range, fx = 0.65-0.90 x width, is 58-75 deg: it holds the lenses of the calibrations we have
// (SCARED's 63 deg, the da Vinci endoscope of EndoNeRF's 59 deg). Throws InputError naming
// `what` unless 10 <= min_deg <= max_deg <= 150.
void SetHorizontalFieldOfView(SynthSequenceOptions& options, double min_deg, double max_deg,
                              const std::string& what);

// One synthetic endoscopic sequence: a random cavity with its texture, a random camera
// (calibration) and appearance, a smoothly moving endoscope inside the cavity and 1-3
// instruments entering from different image borders through fixed trocar points (remote
// centres of motion), their jaws near the wall, moving smoothly. Everything follows from the
// seed: the same seed gives the same sequence. The world frame is the cavity's (mm).
class SynthSequence {
 public:
  SynthSequence(const SynthSequenceOptions& options, uint64_t seed);

  const Camera& camera() const { return camera_; }
  const CavityModel& cavity() const { return cavity_; }
  const TissueTexture& texture() const { return texture_; }
  const Appearance& appearance() const { return appearance_; }
  uint64_t seed() const { return seed_; }
  int num_instruments() const { return static_cast<int>(instruments_.size()); }

  // The state at time `frame` (frames are integers; fractional times serve motion blur).
  SynthFrameState State(double frame) const;

  // The port the endoscope pivots about (world, mm), under SynthCameraMotion::kPort; nullopt
  // under kWander.
  std::optional<Eigen::Vector3d> port_world() const { return port_world_; }

 private:
  struct Oscillation {  // sum of sinusoids: sum_k amplitude_k sin(2 pi t / period_k + phase_k)
    std::vector<Eigen::Vector3d> amplitude;
    std::vector<double> period, phase;
    Eigen::Vector3d At(double t) const;
  };
  struct InstrumentPath {
    Eigen::Vector3d jaw_end_world, trocar_world;
    Oscillation jaw_end_motion, roll_motion, opening_motion;  // roll/opening: x component
    double roll0 = 0;
  };
  Eigen::Isometry3d WorldFromCam(double t) const;

  uint64_t seed_;
  SynthSequenceOptions options_;
  Camera camera_;
  CavityModel cavity_;
  TissueTexture texture_;
  Appearance appearance_;
  Eigen::Vector3d camera_centre0_, camera_target0_;
  Oscillation camera_centre_motion_, camera_target_motion_, camera_roll_motion_;
  double camera_roll0_ = 0;
  std::optional<Eigen::Vector3d> port_world_;  // kPort: the pivot
  double insertion0_mm_ = 0;                   // kPort: the camera's distance from the port
  Oscillation insertion_motion_;               // kPort: x component, mm
  std::vector<InstrumentPath> instruments_;
};

// Distal length of the instrument beyond the shaft's tip (wrist + jaws, closed), for a shaft
// of `radius_mm`: kPsmDistalMm (28.4 mm) scaled by radius / kPsmShaftRadiusMm.
double DistalLengthMm(double radius_mm);

}  // namespace endoscale
