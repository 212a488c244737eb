#pragma once

#include <string>

#include "endoscale/synth/mesh.h"

namespace endoscale {

// The da Vinci PSM tool's distal meshes from SurRoL (MIT licence, meshes/LICENSE), embedded in
// the library, and the offsets of SurRoL's psm.urdf between them. Meshes are in metres, in their
// URDF link frames.
constexpr double kPsmShaftRadiusMm = 4.2;         // main_insertion_link's shaft
constexpr double kPsmClevisProximalMm = 9.10073;  // clevis mesh: z from -9.10073 mm (shaft side)
constexpr double kPsmPitchToYawMm = 9.1;          // psm_tool_yaw_joint origin
constexpr double kPsmJawLengthMm = 10.2;          // psm_tool_tip_joint origin
// From the shaft's end to the closed jaws' tips, along the axis.
constexpr double kPsmDistalMm = kPsmClevisProximalMm + kPsmPitchToYawMm + kPsmJawLengthMm;

// tool_roll_link.STL: the clevis at the shaft's end (the wrist), frame at the pitch joint, z
// distal.
TriangleMesh PsmClevisMesh();
// tool_gripper1_link_wide.obj (jaw 0) or tool_gripper2_link_wide.obj (jaw 1): frame at the yaw
// joint, the jaw along +y. Throws InputError for another jaw index.
TriangleMesh PsmJawMesh(int jaw);

// The bytes of an embedded file of meshes/ (generated at build time); std::out_of_range for a
// name that is not embedded.
std::string EmbeddedPsmFile(const std::string& file_name);

}  // namespace endoscale
