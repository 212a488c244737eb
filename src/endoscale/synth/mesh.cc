#include "endoscale/synth/mesh.h"

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <sstream>
#include <tuple>

#include "endoscale/core/errors.h"

namespace endoscale {

void TriangleMesh::Check(const std::string& name) const {
  ENDOSCALE_CHECK(
      normals.empty() || normals.size() == vertices.size(),
      name << ": " << normals.size() << " normals for " << vertices.size() << " vertices");
  ENDOSCALE_CHECK(texcoords.empty() || texcoords.size() == vertices.size(),
                  name << ": texture coordinates do not match the vertices");
  const int n = static_cast<int>(vertices.size());
  for (const Eigen::Vector3i& t : triangles) {
    ENDOSCALE_CHECK(t.minCoeff() >= 0 && t.maxCoeff() < n, name << ": vertex index out of range");
  }
}

namespace {

// OBJ face corner "i", "i/t", "i//n" or "i/t/n": the vertex index, 0-based.
int ParseObjCorner(const std::string& corner, int num_vertices, const std::string& where) {
  const std::string index_text = corner.substr(0, corner.find('/'));
  size_t used = 0;
  int index = 0;
  try {
    index = std::stoi(index_text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != index_text.size() || index == 0) {
    throw InputError(where, "bad face corner '" + corner + "'");
  }
  const int zero_based = index > 0 ? index - 1 : num_vertices + index;
  if (zero_based < 0 || zero_based >= num_vertices) {
    throw InputError(where, "face refers to vertex " + std::to_string(index) + " of " +
                                std::to_string(num_vertices));
  }
  return zero_based;
}

}  // namespace

TriangleMesh ParseObj(const std::string& text, const std::string& name) {
  TriangleMesh mesh;
  std::istringstream lines(text);
  std::string line;
  int line_number = 0;
  while (std::getline(lines, line)) {
    ++line_number;
    std::istringstream fields(line);
    std::string keyword;
    fields >> keyword;
    const std::string where = name + ":" + std::to_string(line_number);
    if (keyword == "v") {
      Eigen::Vector3f v;
      if (!(fields >> v.x() >> v.y() >> v.z()) || !v.allFinite()) {
        throw InputError(where, "a vertex needs three finite numbers");
      }
      mesh.vertices.push_back(v);
    } else if (keyword == "f") {
      std::vector<int> corners;
      std::string corner;
      while (fields >> corner) {
        corners.push_back(ParseObjCorner(corner, static_cast<int>(mesh.vertices.size()), where));
      }
      if (corners.size() < 3) throw InputError(where, "a face needs at least three corners");
      for (size_t k = 1; k + 1 < corners.size(); ++k) {
        mesh.triangles.emplace_back(corners[0], corners[k], corners[k + 1]);
      }
    }
  }
  if (mesh.triangles.empty()) throw InputError(name, "no faces in the OBJ file");
  ComputeVertexNormals(mesh);
  mesh.Check(name);
  return mesh;
}

TriangleMesh ParseBinaryStl(const std::string& bytes, const std::string& name) {
  constexpr size_t kHeader = 80, kRecord = 50;
  if (bytes.size() >= 5 && bytes.compare(0, 5, "solid") == 0 && bytes.size() < kHeader + 4) {
    throw InputError(name, "ASCII STL is not supported, only binary STL");
  }
  if (bytes.size() < kHeader + 4) throw InputError(name, "too short for a binary STL");
  uint32_t count = 0;
  std::memcpy(&count, bytes.data() + kHeader, 4);
  if (bytes.size() != kHeader + 4 + size_t{count} * kRecord) {
    throw InputError(name, "binary STL declares " + std::to_string(count) + " triangles but has " +
                               std::to_string(bytes.size()) +
                               " bytes (ASCII STL is not supported)");
  }
  TriangleMesh mesh;
  std::map<std::tuple<float, float, float>, int> index_of;
  for (uint32_t i = 0; i < count; ++i) {
    const char* record = bytes.data() + kHeader + 4 + size_t{i} * kRecord;
    Eigen::Vector3i triangle;
    for (int c = 0; c < 3; ++c) {
      float xyz[3];
      std::memcpy(xyz, record + 12 + 12 * c, 12);
      const auto key = std::make_tuple(xyz[0], xyz[1], xyz[2]);
      auto [it, inserted] = index_of.emplace(key, static_cast<int>(mesh.vertices.size()));
      if (inserted) mesh.vertices.emplace_back(xyz[0], xyz[1], xyz[2]);
      triangle[c] = it->second;
    }
    if (!mesh.vertices.back().allFinite()) throw InputError(name, "non-finite vertex");
    mesh.triangles.push_back(triangle);
  }
  if (mesh.triangles.empty()) throw InputError(name, "no triangles in the STL file");
  ComputeVertexNormals(mesh);
  mesh.Check(name);
  return mesh;
}

void ComputeVertexNormals(TriangleMesh& mesh) {
  mesh.normals.assign(mesh.vertices.size(), Eigen::Vector3f::Zero());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    // The cross product's length is twice the area: the weighting comes for free.
    const Eigen::Vector3f area_normal = (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                                            .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (int c = 0; c < 3; ++c) mesh.normals[t[c]] += area_normal;
  }
  for (Eigen::Vector3f& n : mesh.normals) {
    const float norm = n.norm();
    n = norm > 0 ? Eigen::Vector3f(n / norm) : Eigen::Vector3f::UnitZ();
  }
}

void TransformMesh(TriangleMesh& mesh, const Eigen::Matrix3f& rotation,
                   const Eigen::Vector3f& translation, float scale) {
  for (Eigen::Vector3f& v : mesh.vertices) v = scale * (rotation * v) + translation;
  for (Eigen::Vector3f& n : mesh.normals) n = rotation * n;
}

std::pair<Eigen::Vector3f, Eigen::Vector3f> MeshBounds(const TriangleMesh& mesh) {
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(INFINITY), hi = -lo;
  for (const Eigen::Vector3f& v : mesh.vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  return {lo, hi};
}

TriangleMesh MakeCylinderMesh(float radius, float z0, float z1, int segments) {
  ENDOSCALE_CHECK(radius > 0 && z1 > z0 && segments >= 3, "bad cylinder");
  TriangleMesh mesh;
  for (int k = 0; k < segments; ++k) {
    const float angle = 2.f * static_cast<float>(M_PI) * k / segments;
    const float x = radius * std::cos(angle), y = radius * std::sin(angle);
    mesh.vertices.emplace_back(x, y, z0);
    mesh.vertices.emplace_back(x, y, z1);
  }
  const int bottom = static_cast<int>(mesh.vertices.size());
  mesh.vertices.emplace_back(0.f, 0.f, z0);
  mesh.vertices.emplace_back(0.f, 0.f, z1);
  for (int k = 0; k < segments; ++k) {
    const int a0 = 2 * k, a1 = 2 * k + 1;
    const int b0 = 2 * ((k + 1) % segments), b1 = b0 + 1;
    mesh.triangles.emplace_back(a0, b0, a1);
    mesh.triangles.emplace_back(a1, b0, b1);
    mesh.triangles.emplace_back(bottom, b0, a0);
    mesh.triangles.emplace_back(bottom + 1, a1, b1);
  }
  ComputeVertexNormals(mesh);
  return mesh;
}

}  // namespace endoscale
