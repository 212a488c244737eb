#include "endoscale/synth/mesh.h"

#include <gtest/gtest.h>

#include <cstring>

#include "endoscale/core/errors.h"
#include "endoscale/synth/psm_meshes.h"

namespace endoscale {
namespace {

TEST(ParseObj, FansPolygonsAndResolvesNegativeIndices) {
  const TriangleMesh mesh = ParseObj(
      "# a unit square and a triangle\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1/1/1 2/2/1 3//1 4\n"
      "v 0 0 1\nf -1 -5 -4\n",
      "square.obj");
  ASSERT_EQ(mesh.vertices.size(), 5u);
  ASSERT_EQ(mesh.triangles.size(), 3u);
  EXPECT_EQ(mesh.triangles[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(mesh.triangles[2], Eigen::Vector3i(4, 0, 1));
  EXPECT_NEAR(mesh.normals[2].z(), 1.0, 1e-6);  // only in the square: +z, counter-clockwise
}

TEST(ParseObj, NamesTheFileAndLineOfBadData) {
  try {
    ParseObj("v 0 0 0\nv 1 0 0\nf 1 2 7\n", "bad.obj");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "bad.obj:3: face refers to vertex 7 of 2");
  }
  EXPECT_THROW(ParseObj("v 0 0\n", "short.obj"), InputError);
  EXPECT_THROW(ParseObj("v 0 0 0\n", "nofaces.obj"), InputError);
  EXPECT_THROW(ParseObj("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 x 3\n", "text.obj"), InputError);
}

std::string BinaryStl(const std::vector<std::array<float, 9>>& triangles) {
  std::string bytes(80, '\0');
  const uint32_t n = static_cast<uint32_t>(triangles.size());
  bytes.append(reinterpret_cast<const char*>(&n), 4);
  for (const auto& t : triangles) {
    const float normal[3] = {0, 0, 0};
    bytes.append(reinterpret_cast<const char*>(normal), 12);
    bytes.append(reinterpret_cast<const char*>(t.data()), 36);
    bytes.append(2, '\0');
  }
  return bytes;
}

TEST(ParseBinaryStl, MergesSharedVerticesAndRejectsTruncatedFiles) {
  const std::string bytes = BinaryStl({{0, 0, 0, 1, 0, 0, 1, 1, 0}, {0, 0, 0, 1, 1, 0, 0, 1, 0}});
  const TriangleMesh mesh = ParseBinaryStl(bytes, "quad.stl");
  EXPECT_EQ(mesh.vertices.size(), 4u);
  EXPECT_EQ(mesh.triangles.size(), 2u);
  EXPECT_THROW(ParseBinaryStl(bytes.substr(0, bytes.size() - 3), "cut.stl"), InputError);
  EXPECT_THROW(ParseBinaryStl("solid x\nendsolid x\n", "ascii.stl"), InputError);
}

TEST(PsmMeshes, EmbeddedMeshesHaveSurrolsDimensions) {
  const TriangleMesh clevis = PsmClevisMesh();
  const auto [lo, hi] = MeshBounds(clevis);
  EXPECT_NEAR(lo.z() * 1000, -kPsmClevisProximalMm, 1e-3);  // metres; the shaft side
  EXPECT_NEAR(hi.x() * 1000, 4.155, 0.01);                  // about the shaft's 4.2 mm
  for (int jaw : {0, 1}) {
    const TriangleMesh m = PsmJawMesh(jaw);
    EXPECT_EQ(m.vertices.size(), 648u);
    EXPECT_NEAR(MeshBounds(m).second.y() * 1000, kPsmJawLengthMm, 1e-3);
  }
  EXPECT_THROW(PsmJawMesh(2), InputError);
}

TEST(MakeCylinderMesh, IsClosedWithOutwardNormals) {
  const TriangleMesh m = MakeCylinderMesh(2.f, 0.f, 5.f, 16);
  EXPECT_EQ(m.triangles.size(), 64u);
  for (size_t i = 0; i < 32; ++i) {  // the rim vertices: normals point away from the axis
    EXPECT_GT(m.normals[i].head<2>().dot(m.vertices[i].head<2>()), 0);
  }
}

}  // namespace
}  // namespace endoscale
