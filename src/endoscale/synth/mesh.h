#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace endoscale {

// An indexed triangle mesh with one smooth normal per vertex, in the units of its file.
struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3f> normals;       // unit, one per vertex (ComputeVertexNormals)
  std::vector<Eigen::Vector2f> texcoords;     // one per vertex, or empty
  std::vector<Eigen::Vector3i> triangles;     // vertex indices, counter-clockwise
  void Check(const std::string& name) const;  // InternalError on bad indices or sizes
};

// Parses Wavefront OBJ text: `v` lines and `f` lines (triangles or convex polygons, fanned;
// `i`, `i/t`, `i//n`, `i/t/n` and negative indices). Normals and texture coordinates in the
// file are ignored: ComputeVertexNormals makes smooth ones. Throws InputError naming `name`
// and the line for malformed or out-of-range data, and for a mesh without triangles.
TriangleMesh ParseObj(const std::string& text, const std::string& name);

// Parses a binary STL (80-byte header, uint32 count, 50 bytes per triangle). STL repeats each
// vertex per triangle; identical positions are merged so that normals are smooth across
// triangles. Throws InputError naming `name` for a truncated file or an ASCII STL.
TriangleMesh ParseBinaryStl(const std::string& bytes, const std::string& name);

// Area-weighted vertex normals, replacing `normals`. Degenerate triangles contribute nothing;
// a vertex of only degenerate triangles gets +z.
void ComputeVertexNormals(TriangleMesh& mesh);

// p' = scale * R p + t for vertices, n' = R n for normals (R a rotation).
void TransformMesh(TriangleMesh& mesh, const Eigen::Matrix3f& rotation,
                   const Eigen::Vector3f& translation, float scale = 1.f);

// Axis-aligned bounds of the vertices: (min, max).
std::pair<Eigen::Vector3f, Eigen::Vector3f> MeshBounds(const TriangleMesh& mesh);

// A closed cylinder (side and two caps) around the z axis from z0 to z1, `segments` around.
TriangleMesh MakeCylinderMesh(float radius, float z0, float z1, int segments);

}  // namespace endoscale
