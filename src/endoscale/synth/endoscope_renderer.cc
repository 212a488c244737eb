#include "endoscale/synth/endoscope_renderer.h"

#include <embree3/rtcore.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "endoscale/core/errors.h"
#include "endoscale/core/threads.h"
#include "endoscale/synth/psm_meshes.h"
#include "endoscale/synth/ray_cylinder.h"

namespace endoscale {
namespace {

constexpr double kShaftLengthMm = 600;  // beyond any trocar: the shaft always leaves the view
constexpr double kReferenceMm = 60;     // unit radiance: a white surface facing the light here

// What a surface is made of, for shading.
struct Material {
  Eigen::Vector3d albedo;  // BGR, linear
  double specular, shininess;
};

// One part of an instrument in the frame L of the instrument (origin at the tip, z along the
// axis direction, towards the trocar), for a shaft of radius 4.2 mm: the PSM's own size.
// Scaled by radius / 4.2 at render time.
struct PartPlacement {
  Eigen::Matrix3d rotation;  // L_from_part
  Eigen::Vector3d translation_mm;
  double unit_mm;  // the mesh's unit in mm (1000 for SurRoL's metres)
};

Eigen::Matrix3d UrdfRpy(double roll, double pitch, double yaw) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// psm.urdf: the clevis (tool_roll_link) frame R has its origin at the pitch joint, z distal;
// the shaft meets the clevis at z_R = -9.10073 mm (the clevis mesh's proximal end).
// L_from_R turns z distal into -z_L and puts that proximal end at the tip.
PartPlacement ClevisPlacement() {
  return {Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix(),
          Eigen::Vector3d(0, 0, -kPsmClevisProximalMm), 1000.0};
}

// The pitch link (no mesh in SurRoL's visual set): a rod from the pitch joint to the jaws.
PartPlacement PitchLinkPlacement() {
  PartPlacement p = ClevisPlacement();
  p.unit_mm = 1.0;
  return p;
}

// psm.urdf: pitch joint rpy (-pi/2, -pi/2, 0) at R's origin, yaw joint rpy (-pi/2, -pi/2, 0)
// at 9.1 mm along the pitch frame's x (= R's z); each gripper turns about the yaw frame's z,
// gripper1 by -q and gripper2 by +q (the mimic joint), q = half the opening.
PartPlacement JawPlacement(int jaw, double opening_rad) {
  const PartPlacement clevis = ClevisPlacement();
  const Eigen::Matrix3d R_from_pitch = UrdfRpy(-M_PI / 2, -M_PI / 2, 0);
  const Eigen::Matrix3d R_from_yaw = R_from_pitch * UrdfRpy(-M_PI / 2, -M_PI / 2, 0);
  const double q = (jaw == 0 ? -0.5 : 0.5) * opening_rad;
  const Eigen::Matrix3d R_from_jaw =
      R_from_yaw * Eigen::AngleAxisd(q, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d yaw_joint_R = R_from_pitch * Eigen::Vector3d(kPsmPitchToYawMm, 0, 0);
  return {clevis.rotation * R_from_jaw, clevis.rotation * yaw_joint_R + clevis.translation_mm,
          1000.0};
}

// cam_from_L: z_L along the axis direction, x_L turned by `roll` about it.
Eigen::Isometry3d CamFromInstrument(const SynthInstrument& instrument) {
  const Eigen::Vector3d z = instrument.axis_direction_cam.normalized();
  const Eigen::Vector3d helper =
      std::abs(z.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d x0 = (helper - helper.dot(z) * z).normalized();
  const Eigen::Vector3d x = Eigen::AngleAxisd(instrument.roll_rad, z) * x0;
  Eigen::Isometry3d cam_from_l = Eigen::Isometry3d::Identity();
  cam_from_l.linear() << x, z.cross(x), z;
  cam_from_l.translation() = instrument.tip_cam;
  return cam_from_l;
}

RTCScene MeshScene(RTCDevice device, const TriangleMesh& mesh) {
  RTCGeometry geometry = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0,
                                                               RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                               mesh.vertices.size()));
  auto* indices = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                              3 * sizeof(unsigned), mesh.triangles.size()));
  ENDOSCALE_CHECK(vertices && indices,
                  "Embree could not allocate a mesh: " << rtcGetDeviceError(device));
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    for (int c = 0; c < 3; ++c) vertices[3 * i + c] = mesh.vertices[i][c];
  }
  for (size_t i = 0; i < mesh.triangles.size(); ++i) {
    for (int c = 0; c < 3; ++c) indices[3 * i + c] = static_cast<unsigned>(mesh.triangles[i][c]);
  }
  rtcCommitGeometry(geometry);
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
  rtcAttachGeometry(scene, geometry);
  rtcReleaseGeometry(geometry);
  rtcCommitScene(scene);
  return scene;
}

}  // namespace

void EndoscopeRenderOptions::Check() const {
  if (threads < 0) throw InputError("render options: threads", "must be >= 0 (0 = all cores)");
}

struct EndoscopeRenderer::Impl {
  // One instanced part in the frame's top-level scene.
  struct Instance {
    PartLabel label;
    int instrument;  // -1 for the tissue
    const TriangleMesh* mesh;
    Eigen::Matrix3f rotation;  // cam_from_part, for normals
  };
  struct GBuffer {
    cv::Mat radiance, depth, labels, instances;
  };

  const SynthSequence& sequence;
  EndoscopeRenderOptions options;
  int threads;
  RTCDevice device = nullptr;
  TriangleMesh cavity_mesh, clevis, pitch_link, jaws[2];
  RTCScene cavity_scene = nullptr, clevis_scene = nullptr, pitch_scene = nullptr,
           jaw_scenes[2] = {nullptr, nullptr};
  cv::Mat rays, vignette, field_stop, smoke;
  std::array<float, 4096> gamma_lut;
  double exposure = 1;  // per sequence: light gain x auto-exposure of frame 0

  Impl(const SynthSequence& seq, const EndoscopeRenderOptions& o)
      : sequence(seq), options((o.Check(), o)), threads(ResolveThreadCount(o.threads)) {
    const std::string config = "threads=" + std::to_string(threads);
    device = rtcNewDevice(config.c_str());
    ENDOSCALE_CHECK(device, "Embree: rtcNewDevice failed: " << rtcGetDeviceError(nullptr));
    cavity_mesh = CavityMesh(seq.cavity(), 192, 384);
    clevis = PsmClevisMesh();
    pitch_link = MakeCylinderMesh(2.2f, 0.f, 8.f, 24);
    jaws[0] = PsmJawMesh(0);
    jaws[1] = PsmJawMesh(1);
    cavity_scene = MeshScene(device, cavity_mesh);
    clevis_scene = MeshScene(device, clevis);
    pitch_scene = MeshScene(device, pitch_link);
    for (int j = 0; j < 2; ++j) jaw_scenes[j] = MeshScene(device, jaws[j]);
    MakeRays();
    MakeScreenEffects();
    MakeHighlightTables();
    AutoExpose();
    for (size_t i = 0; i < gamma_lut.size(); ++i) {
      gamma_lut[i] = 255.f * std::pow(static_cast<float>(i) / (gamma_lut.size() - 1), 1.f / 2.2f);
    }
  }

  ~Impl() {
    for (RTCScene s : {cavity_scene, clevis_scene, pitch_scene, jaw_scenes[0], jaw_scenes[1]}) {
      if (s) rtcReleaseScene(s);
    }
    if (device) rtcReleaseDevice(device);
  }

  void MakeRays() {
    const Camera& camera = sequence.camera();
    const int W = camera.width(), H = camera.height();
    std::vector<Eigen::Vector2d> pixels;
    pixels.reserve(static_cast<size_t>(W) * H);
    for (int v = 0; v < H; ++v) {
      for (int u = 0; u < W; ++u) pixels.emplace_back(u, v);
    }
    const std::vector<Eigen::Vector2d> xy = camera.PixelsToNormalized(pixels);
    rays.create(H, W, CV_64FC2);
    for (int v = 0; v < H; ++v) {
      for (int u = 0; u < W; ++u) {
        const Eigen::Vector2d& r = xy[static_cast<size_t>(v) * W + u];
        rays.at<cv::Vec2d>(v, u) = cv::Vec2d(r.x(), r.y());
      }
    }
  }

  void MakeScreenEffects() {
    const Appearance& look = sequence.appearance();
    const int W = rays.cols, H = rays.rows;
    const double cx = (W - 1) / 2.0, cy = (H - 1) / 2.0, half_diagonal = std::hypot(cx, cy);
    vignette.create(H, W, CV_32F);
    field_stop.create(H, W, CV_8U);
    for (int v = 0; v < H; ++v) {
      for (int u = 0; u < W; ++u) {
        const double rho = std::hypot(u - cx, v - cy) / half_diagonal;
        vignette.at<float>(v, u) = static_cast<float>(1 - look.vignetting * rho * rho);
        const bool lit = (look.field_stop <= 0 || rho <= look.field_stop) &&
                         (look.letterbox <= 0 || std::abs(u - cx) <= look.letterbox * W / 2);
        field_stop.at<uint8_t>(v, u) = lit ? 255 : 0;
      }
    }
    if (look.smoke_density > 0) {
      cv::RNG rng(sequence.seed() ^ 0x5eed5eedULL);
      cv::Mat coarse(H / 32 + 8, W / 32 + 8, CV_32F);
      rng.fill(coarse, cv::RNG::UNIFORM, 0.0, 1.0);
      cv::resize(coarse, smoke, cv::Size(W + 256, H + 256), 0, 0, cv::INTER_CUBIC);
      cv::GaussianBlur(smoke, smoke, cv::Size(0, 0), 24);
      cv::normalize(smoke, smoke, 0, 1, cv::NORM_MINMAX);
    }
  }

  // Endoscopes adapt their exposure; here once per sequence, on frame 0, so that frames of a
  // sequence stay photometrically consistent: the 95th percentile of the brightest channel goes
  // to 0.95, times the appearance's light gain.
  void AutoExpose() {
    exposure = 1;
    const GBuffer g = RenderState(sequence.State(0), true);
    std::vector<float> levels;
    for (int v = 0; v < g.depth.rows; v += 2) {
      for (int u = 0; u < g.depth.cols; u += 2) {
        if (g.depth.at<float>(v, u) <= 0) continue;
        const cv::Vec3f c = g.radiance.at<cv::Vec3f>(v, u);
        levels.push_back(std::max({c[0], c[1], c[2]}));
      }
    }
    float p95 = 1;
    if (!levels.empty()) {
      auto nth = levels.begin() + static_cast<std::ptrdiff_t>(0.95 * (levels.size() - 1));
      std::nth_element(levels.begin(), nth, levels.end());
      p95 = std::max(*nth, 1e-6f);
    }
    exposure = sequence.appearance().light_gain * 0.95 / p95;
  }

  // cos^shininess, tabulated per material (pow is a third of the shading time otherwise).
  static constexpr int kHighlightSteps = 1024;
  std::array<std::vector<float>, 4> highlight_lut;
  void MakeHighlightTables() {
    for (int label = 0; label < 4; ++label) {
      const double shininess = MaterialOf(static_cast<PartLabel>(label)).shininess;
      highlight_lut[label].resize(kHighlightSteps + 1);
      for (int i = 0; i <= kHighlightSteps; ++i) {
        highlight_lut[label][i] =
            static_cast<float>(std::pow(static_cast<double>(i) / kHighlightSteps, shininess));
      }
    }
  }
  float Highlight(PartLabel label, float cos_i) const {
    const float x = cos_i * kHighlightSteps;
    const int i = std::min(static_cast<int>(x), kHighlightSteps - 1);
    const std::vector<float>& lut = highlight_lut[static_cast<int>(label)];
    return lut[i] + (x - i) * (lut[i + 1] - lut[i]);
  }

  Material MaterialOf(PartLabel label) const {
    const Appearance& a = sequence.appearance();
    switch (label) {
      case PartLabel::kShaft:
        return {a.shaft_albedo, a.metal_specular, a.metal_shininess};
      case PartLabel::kWrist:
        return {a.wrist_albedo, a.metal_specular, a.metal_shininess};
      case PartLabel::kJaws:
        return {a.jaw_albedo, a.metal_specular, a.metal_shininess};
      case PartLabel::kBackground:
        break;
    }
    return {Eigen::Vector3d::Zero(), a.tissue_specular, a.tissue_shininess};
  }

  std::vector<Instance> BuildFrameScene(const SynthFrameState& state, RTCScene top) const {
    std::vector<Instance> instances;
    auto add = [&](RTCScene prototype, const Eigen::Affine3d& cam_from_part, PartLabel label,
                   int instrument, const TriangleMesh* mesh) {
      RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
      rtcSetGeometryInstancedScene(g, prototype);
      const Eigen::Matrix<float, 3, 4> xfm = cam_from_part.matrix().topRows<3>().cast<float>();
      rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, xfm.data());
      rtcCommitGeometry(g);
      const unsigned id = rtcAttachGeometry(top, g);
      rtcReleaseGeometry(g);
      ENDOSCALE_CHECK(id == instances.size(), "Embree instance ids are not sequential");
      Eigen::Matrix3d rotation = cam_from_part.linear();
      rotation /= std::cbrt(rotation.determinant());  // strip the uniform scale
      instances.push_back({label, instrument, mesh, rotation.cast<float>()});
    };
    const Eigen::Isometry3d cam_from_world = state.world_from_cam.inverse();
    add(cavity_scene, Eigen::Affine3d(cam_from_world.matrix()), PartLabel::kBackground, -1,
        &cavity_mesh);
    for (size_t i = 0; i < state.instruments.size(); ++i) {
      const SynthInstrument& instrument = state.instruments[i];
      const double scale = instrument.radius_mm / kPsmShaftRadiusMm;
      const Eigen::Isometry3d cam_from_l = CamFromInstrument(instrument);
      auto place = [&](const PartPlacement& p) {
        Eigen::Affine3d l_from_part = Eigen::Affine3d::Identity();
        l_from_part.linear() = p.rotation * (p.unit_mm * scale);
        l_from_part.translation() = p.translation_mm * scale;
        return Eigen::Affine3d(cam_from_l.matrix()) * l_from_part;
      };
      const int index = static_cast<int>(i);
      add(clevis_scene, place(ClevisPlacement()), PartLabel::kWrist, index, &clevis);
      add(pitch_scene, place(PitchLinkPlacement()), PartLabel::kWrist, index, &pitch_link);
      for (int j = 0; j < 2; ++j) {
        add(jaw_scenes[j], place(JawPlacement(j, instrument.jaw_opening_rad)), PartLabel::kJaws,
            index, &jaws[j]);
      }
    }
    rtcCommitScene(top);
    return instances;
  }

  // Bilinear texel (B, G, R albedo in [0, 1]) and the bump height's gradient (per texel) at
  // (u, v): u wraps around (longitude), v is clamped.
  void SampleTissue(float u, float v, Eigen::Vector3f& albedo, Eigen::Vector2f& gradient) const {
    const cv::Mat& tex = sequence.texture().texels;
    const int W = tex.cols, H = tex.rows;
    const float x = u * W - 0.5f, y = std::clamp(v * H - 0.5f, 0.f, H - 2.001f);
    const float fx = std::floor(x), fy = std::floor(y);
    const float ax = x - fx, ay = y - fy;
    // u is in [0, 1]: one wrap at most either way (no integer division: it is slow here).
    int x0 = static_cast<int>(fx);
    if (x0 < 0) x0 += W;
    if (x0 >= W) x0 -= W;
    const int x1 = x0 + 1 == W ? 0 : x0 + 1;
    const int y0 = static_cast<int>(fy);
    const cv::Vec4b* r0 = tex.ptr<cv::Vec4b>(y0);
    const cv::Vec4b* r1 = tex.ptr<cv::Vec4b>(y0 + 1);
    const float w00 = (1 - ax) * (1 - ay), w01 = ax * (1 - ay), w10 = (1 - ax) * ay, w11 = ax * ay;
    for (int c = 0; c < 3; ++c) {
      albedo[c] =
          (w00 * r0[x0][c] + w01 * r0[x1][c] + w10 * r1[x0][c] + w11 * r1[x1][c]) * (1.f / 255);
    }
    // The height's differences across the cell: a gradient in texels (height units of 1/255).
    gradient.x() =
        ((r0[x1][3] - r0[x0][3]) * (1 - ay) + (r1[x1][3] - r1[x0][3]) * ay) * (1.f / 255);
    gradient.y() =
        ((r1[x0][3] - r0[x0][3]) * (1 - ax) + (r1[x1][3] - r0[x1][3]) * ax) * (1.f / 255);
  }

  // Nearest surface along the ray through pixel ray r: the Embree hit (meshes) or a shaft.
  struct PixelHit {
    double depth = INFINITY;
    PartLabel label = PartLabel::kBackground;
    int instrument = -1;
    const Instance* mesh = nullptr;  // null for a shaft
    unsigned primitive = 0;
    float b1 = 0, b2 = 0;  // barycentric coordinates on the mesh triangle
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // shafts only
  };

  Eigen::Vector3f ShadePixel(const PixelHit& hit, const Eigen::Vector3d& r,
                             const SynthFrameState& state) const {
    const Appearance& look = sequence.appearance();
    Material material = MaterialOf(hit.label);
    const bool surgical_shaft = !hit.mesh && hit.label == PartLabel::kShaft && !look.shafts.empty();
    if (surgical_shaft) {
      const SynthInstrument& instrument = state.instruments[hit.instrument];
      const ShaftSurface surface =
          ShaftSurfaceAt(look.shafts[instrument.id % look.shafts.size()], instrument.tip_cam,
                         instrument.axis_direction_cam.normalized(), instrument.radius_mm,
                         instrument.roll_rad, hit.depth * r);
      material = {surface.albedo, surface.specular, surface.shininess};
    }
    Eigen::Vector3f albedo = material.albedo.cast<float>();
    Eigen::Vector3f normal = hit.normal.cast<float>();
    if (hit.mesh) {
      const TriangleMesh& mesh = *hit.mesh->mesh;
      const Eigen::Vector3i& tri = mesh.triangles[hit.primitive];
      const float b0 = 1.f - hit.b1 - hit.b2;
      Eigen::Vector3f n =
          b0 * mesh.normals[tri[0]] + hit.b1 * mesh.normals[tri[1]] + hit.b2 * mesh.normals[tri[2]];
      if (hit.label == PartLabel::kBackground) {
        const auto& t = mesh.texcoords;
        const Eigen::Vector2f uv = b0 * t[tri[0]] + hit.b1 * t[tri[1]] + hit.b2 * t[tri[2]];
        Eigen::Vector2f gradient;
        SampleTissue(uv.x(), uv.y(), albedo, gradient);
        // Tilt the normal down the bump's slope, in a tangent frame of the wall. The frame is
        // left unnormalised (its length is sin(normal, y): the bumps fade towards the poles)
        // because normalising is a large part of the shading time.
        const Eigen::Vector3f t1 = Eigen::Vector3f::UnitY().cross(n);
        const Eigen::Vector3f t2 = n.cross(t1);
        n -= static_cast<float>(look.bump_strength) * (gradient.x() * t1 + gradient.y() * t2);
      }
      normal = hit.mesh->rotation * n;
      normal *= 1.f / std::sqrt(normal.squaredNorm());
    }
    const Eigen::Vector3f p = (hit.depth * r).cast<float>();
    const float inverse_distance2 = 1.f / p.squaredNorm();
    const float cos_i = std::min(
        1.f, std::abs(normal.dot(p)) * std::sqrt(inverse_distance2));  // light at the camera
    const float falloff = static_cast<float>(kReferenceMm * kReferenceMm) * inverse_distance2;
    // Blinn-Phong with light and eye together: the half vector is the direction to both.
    const float highlight =
        static_cast<float>(material.specular) *
        (surgical_shaft ? std::pow(cos_i, static_cast<float>(material.shininess))
                        : Highlight(hit.label, cos_i));
    return static_cast<float>(exposure) * falloff *
           (albedo * (0.08f + 0.92f * cos_i) + Eigen::Vector3f::Constant(highlight));
  }

  // Ray casting (Embree packets of 4 x 4 pixels) and shading of rows [row_begin, row_end).
  void RenderRows(const SynthFrameState& state, RTCScene top,
                  const std::vector<Instance>& instances, int row_begin, int row_end, GBuffer& out,
                  bool shade) const {
    std::vector<Eigen::Vector3f> shaft_point, shaft_direction;
    std::vector<float> shaft_reach2;
    for (const SynthInstrument& s : state.instruments) {
      shaft_point.push_back(s.tip_cam.cast<float>());
      shaft_direction.push_back(s.axis_direction_cam.normalized().cast<float>());
      const double reach = s.radius_mm * (1 + 1e-3) + 1e-2;
      shaft_reach2.push_back(static_cast<float>(reach * reach));
    }
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    constexpr int kTile = 4;
    for (int v0 = row_begin; v0 < row_end; v0 += kTile) {
      for (int u0 = 0; u0 < rays.cols; u0 += kTile) {
        alignas(64) RTCRayHit16 packet;
        alignas(64) int valid[16];
        for (int k = 0; k < 16; ++k) {
          const int u = u0 + k % kTile, v = v0 + k / kTile;
          const bool inside = u < rays.cols && v < row_end;
          valid[k] = inside && field_stop.at<uint8_t>(v, u) ? -1 : 0;
          const cv::Vec2d ray = inside ? rays.at<cv::Vec2d>(v, u) : cv::Vec2d(0, 0);
          packet.ray.org_x[k] = packet.ray.org_y[k] = packet.ray.org_z[k] = 0.f;
          packet.ray.dir_x[k] = static_cast<float>(ray[0]);
          packet.ray.dir_y[k] = static_cast<float>(ray[1]);
          packet.ray.dir_z[k] = 1.f;
          packet.ray.tnear[k] = 0.f;
          packet.ray.tfar[k] = INFINITY;
          packet.ray.time[k] = 0.f;
          packet.ray.mask[k] = ~0u;
          packet.ray.id[k] = k;
          packet.ray.flags[k] = 0;
          packet.hit.geomID[k] = packet.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect16(valid, top, &context, &packet);
        for (int k = 0; k < 16; ++k) {
          const int u = u0 + k % kTile, v = v0 + k / kTile;
          if (u >= rays.cols || v >= row_end) continue;
          out.depth.at<float>(v, u) = 0;
          out.labels.at<uint8_t>(v, u) = 0;
          out.instances.at<uint8_t>(v, u) = 0;
          if (shade) out.radiance.at<cv::Vec3f>(v, u) = cv::Vec3f(0, 0, 0);
          if (!valid[k]) continue;
          const cv::Vec2d ray = rays.at<cv::Vec2d>(v, u);
          const Eigen::Vector3d r(ray[0], ray[1], 1.0);
          PixelHit hit;
          if (packet.hit.instID[0][k] != RTC_INVALID_GEOMETRY_ID) {
            hit.depth = packet.ray.tfar[k];
            hit.mesh = &instances[packet.hit.instID[0][k]];
            hit.label = hit.mesh->label;
            hit.instrument = hit.mesh->instrument;
            hit.primitive = packet.hit.primID[k];
            hit.b1 = packet.hit.u[k];
            hit.b2 = packet.hit.v[k];
          }
          // Shafts in closed form, double precision: their depth is the cylinder's exactly.
          // A float pre-test first: the ray's line passes within R of the axis iff
          //   (P . (r x a))^2 <= R^2 |r x a|^2  (P a point of the axis, a its direction),
          // with a margin far above float rounding; most rays miss every shaft.
          const Eigen::Vector3f rf = r.cast<float>();
          for (size_t i = 0; i < state.instruments.size(); ++i) {
            const SynthInstrument& s = state.instruments[i];
            const Eigen::Vector3f rxa = rf.cross(shaft_direction[i]);
            const float offset = shaft_point[i].dot(rxa);
            if (offset * offset > shaft_reach2[i] * rxa.squaredNorm()) continue;
            const CylinderHit c = IntersectCappedCylinder(r, s.tip_cam, s.axis_direction_cam,
                                                          kShaftLengthMm, s.radius_mm);
            if (c.t < hit.depth) {
              hit.depth = c.t;
              hit.label =
                  c.on_side ? PartLabel::kShaft : PartLabel::kWrist;  // the cap hides in the clevis
              hit.instrument = static_cast<int>(i);
              hit.normal = c.normal;
              hit.mesh = nullptr;
            }
          }
          if (!std::isfinite(hit.depth)) continue;  // a hole in the wall: nothing seen
          out.depth.at<float>(v, u) = static_cast<float>(hit.depth);
          out.labels.at<uint8_t>(v, u) = static_cast<uint8_t>(hit.label);
          out.instances.at<uint8_t>(v, u) = static_cast<uint8_t>(hit.instrument + 1);
          if (shade) {
            const Eigen::Vector3f c = ShadePixel(hit, r, state);
            out.radiance.at<cv::Vec3f>(v, u) = cv::Vec3f(c[0], c[1], c[2]);
          }
        }
      }
    }
  }

  GBuffer RenderState(const SynthFrameState& state, bool shade) const {
    const int W = rays.cols, H = rays.rows;
    GBuffer out;
    out.depth.create(H, W, CV_32F);
    out.labels.create(H, W, CV_8U);
    out.instances.create(H, W, CV_8U);
    if (shade) out.radiance.create(H, W, CV_32FC3);
    RTCScene top = rtcNewScene(device);
    const std::vector<Instance> instances = BuildFrameScene(state, top);
    ForEachRowBlock(H, [&](int block, int begin, int end) {
      (void)block;
      RenderRows(state, top, instances, begin, end, out, shade);
    });
    rtcReleaseScene(top);
    return out;
  }

  // Calls fn(block, row_begin, row_end) for blocks of kRowBlock rows of an image of `rows`
  // rows, on `threads` threads. Blocks are handed out by a counter, and every block's result
  // depends only on its index: the image does not depend on who rendered which block.
  static constexpr int kRowBlock = 8;
  template <typename Fn>
  void ForEachRowBlock(int rows, const Fn& fn) const {
    std::atomic<int> next{0};
    auto worker = [&] {
      for (int b = next++; b * kRowBlock < rows; b = next++) {
        fn(b, b * kRowBlock, std::min(rows, (b + 1) * kRowBlock));
      }
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
    worker();
    for (std::thread& t : pool) t.join();
  }

  // From scene radiance to an 8-bit image: smoke and vignetting, optics blur, gamma, noise.
  cv::Mat Develop(cv::Mat radiance, const cv::Mat& depth, int frame) const {
    const Appearance& look = sequence.appearance();
    const int W = radiance.cols, H = radiance.rows;
    cv::Mat field;
    if (look.smoke_density > 0) {  // a drifting haze
      const int dx = static_cast<int>(128 + 120 * std::sin(frame / 40.0));
      const int dy = static_cast<int>(128 + 120 * std::cos(frame / 55.0));
      field = smoke(cv::Rect(dx, dy, W, H));
    }
    const float density = static_cast<float>(look.smoke_density);
    const float white = 0.55f;
    ForEachRowBlock(H, [&](int, int begin, int end) {
      for (int v = begin; v < end; ++v) {
        cv::Vec3f* row = radiance.ptr<cv::Vec3f>(v);
        const float* z = depth.ptr<float>(v);
        const float* fall = vignette.ptr<float>(v);
        const float* f = field.empty() ? nullptr : field.ptr<float>(v);
        for (int u = 0; u < W; ++u) {
          if (f && z[u] > 0) {
            // Smoke scatters the endoscope's light back, the more the deeper the view.
            const float a = density * (0.3f + 0.7f * f[u]) * (1.f - std::exp(-z[u] / 70.f));
            row[u] = row[u] * (1.f - a) + cv::Vec3f(white, white, white * 1.03f) * a;
          }
          row[u] *= fall[u];
        }
      }
    });
    cv::GaussianBlur(radiance, radiance, cv::Size(0, 0), look.blur_sigma_px);
    cv::Mat image(H, W, CV_8UC3);
    const float lut_scale = static_cast<float>(gamma_lut.size() - 1);
    const float read2 = static_cast<float>(look.read_noise * look.read_noise);
    const float shot2 = static_cast<float>(look.shot_noise * look.shot_noise);
    ForEachRowBlock(H, [&](int block, int begin, int end) {
      cv::Mat noise;
      if (options.noise) {  // seeded per block: the same whatever the thread count
        noise.create(end - begin, W, CV_32FC3);
        cv::RNG rng(sequence.seed() * 0x9E3779B97F4A7C15ULL + (static_cast<uint64_t>(frame) << 20) +
                    block + 1);
        rng.fill(noise, cv::RNG::NORMAL, 0.0, 1.0);
      }
      for (int v = begin; v < end; ++v) {
        const cv::Vec3f* in = radiance.ptr<cv::Vec3f>(v);
        const cv::Vec3f* n = noise.empty() ? nullptr : noise.ptr<cv::Vec3f>(v - begin);
        const uint8_t* lit = field_stop.ptr<uint8_t>(v);
        cv::Vec3b* out = image.ptr<cv::Vec3b>(v);
        for (int u = 0; u < W; ++u) {
          if (!lit[u] && look.letterbox > 0) {  // padding: one grey, no sensor behind it
            out[u] = cv::Vec3b::all(cv::saturate_cast<uint8_t>(look.letterbox_level));
            continue;
          }
          for (int c = 0; c < 3; ++c) {
            const float x = lit[u] ? std::clamp(in[u][c], 0.f, 1.f) : 0.f;
            float level = gamma_lut[static_cast<size_t>(x * lut_scale + 0.5f)];
            if (n) level += std::sqrt(read2 + shot2 * level) * n[u][c];
            out[u][c] = cv::saturate_cast<uint8_t>(level);
          }
        }
      }
    });
    return image;
  }
};

EndoscopeRenderer::EndoscopeRenderer(const SynthSequence& sequence,
                                     const EndoscopeRenderOptions& options)
    : impl_(std::make_unique<Impl>(sequence, options)) {}

EndoscopeRenderer::~EndoscopeRenderer() = default;

const cv::Mat& EndoscopeRenderer::rays() const { return impl_->rays; }

RenderedFrame EndoscopeRenderer::Render(int frame) const {
  if (frame < 0) throw InputError("frame", "must be >= 0, got " + std::to_string(frame));
  const bool shade = impl_->options.render_image;
  Impl::GBuffer g = impl_->RenderState(impl_->sequence.State(frame), shade);
  RenderedFrame out;
  out.depth_mm = g.depth;
  out.labels = g.labels;
  out.instance_ids = g.instances;
  if (!shade) return out;
  const int samples = impl_->sequence.appearance().motion_blur_samples;
  if (samples > 1) {
    // Sub-frames over the frame's exposure, centred on it; ground truth stays the centre's.
    cv::Mat sum = g.radiance.clone();
    for (int k = 0; k < samples; ++k) {
      const double t = frame + (k + 0.5) / samples - 0.5;
      if (std::abs(t - frame) < 1e-9) continue;
      sum += impl_->RenderState(impl_->sequence.State(t), true).radiance;
    }
    const bool centre_included = samples % 2 == 1;
    g.radiance = sum / static_cast<double>(centre_included ? samples : samples + 1);
  }
  out.image = impl_->Develop(std::move(g.radiance), g.depth, frame);
  return out;
}

}  // namespace endoscale
