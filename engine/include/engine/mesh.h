#pragma once
// An indexed triangle mesh in some named frame (the CT frame, LPS mm, unless a caller says
// otherwise). Triangles are counter-clockwise seen from outside: the right-hand normal points out.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

namespace og {

struct Mesh {
  std::vector<Eigen::Vector3f> positions_mm;
  std::vector<Eigen::Vector3f> normals;              ///< per vertex, unit length; empty or same size
  std::vector<std::array<uint32_t, 3>> triangles;

  size_t vertex_count() const { return positions_mm.size(); }
  size_t triangle_count() const { return triangles.size(); }
  bool empty() const { return triangles.empty(); }
};

}  // namespace og
