// A downstream program: solves a shaft axis from the forward model's edges.
#include <cstdio>

#include "endoscale/geometry/cylinder.h"

int main() {
  const auto axis = endoscale::CylinderAxis::Through({10, -5, 80}, {1, 0.2, -0.5}, 4.5);
  const auto normals = endoscale::EdgeNormalsFromAxis(axis);
  if (!normals) return 1;
  const auto solved = endoscale::AxisFromEdgeNormals((*normals)[0], (*normals)[1], 4.5);
  if (!solved) return 1;
  const double error = (solved->point - axis.point).norm();
  std::printf("axis point error %.3g mm\n", error);
  return error < 1e-9 ? 0 : 1;
}
