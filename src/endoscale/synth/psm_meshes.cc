#include "endoscale/synth/psm_meshes.h"

#include "endoscale/core/errors.h"

namespace endoscale {

TriangleMesh PsmClevisMesh() {
  return ParseBinaryStl(EmbeddedPsmFile("tool_roll_link.STL"), "tool_roll_link.STL");
}

TriangleMesh PsmJawMesh(int jaw) {
  if (jaw != 0 && jaw != 1) throw InputError("jaw", "must be 0 or 1, got " + std::to_string(jaw));
  const std::string name = jaw == 0 ? "tool_gripper1_link_wide.obj" : "tool_gripper2_link_wide.obj";
  return ParseObj(EmbeddedPsmFile(name), name);
}

}  // namespace endoscale
