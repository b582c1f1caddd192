#pragma once
// The VTK side of bench_collision.cpp, in its own translation unit: VTK 9.1's headers do not
// compile as C++20, so bench_collision_vtk.cpp is built as C++17 and this interface uses only
// standard types.
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace og::bench {

/// A triangle mesh as plain arrays: xyz per vertex (mm), three vertex indices per triangle.
struct PlainMesh {
  const float* positions_mm = nullptr;
  size_t vertex_count = 0;
  const uint32_t* triangles = nullptr;
  size_t triangle_count = 0;
};

/// What vtkCollisionDetectionFilter found: its contact count and the distinct (a, b) triangle pairs.
struct VtkCollision {
  size_t contacts = 0;                               ///< GetNumberOfContacts()
  std::vector<std::pair<uint32_t, uint32_t>> pairs;  ///< distinct (triangle of a, triangle of b), sorted
  double ms = 0;                                     ///< the whole filter run (OBB trees included)
};

/// vtkCollisionDetectionFilter in all-contacts mode on a (identity) and b (mapped into a's frame by
/// T_a_b, 4x4 row-major), one run from scratch: the filter builds its OBB trees each time.
VtkCollision vtk_collide(const PlainMesh& a, const PlainMesh& b, const double T_a_b[16]);

}  // namespace og::bench
