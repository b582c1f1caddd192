#pragma once
// Measurements and clean-up of triangle meshes, and generators of two simple closed ones. Free
// functions over og::Mesh. Each function that takes a mesh throws og::ArgumentError when a triangle
// refers to a vertex that does not exist.
#include <Eigen/Core>
#include <cstddef>

#include "engine/mesh.h"

namespace og {

struct MeshTopology {
  size_t boundary_edges = 0;       ///< undirected edges used by exactly one triangle
  size_t non_manifold_edges = 0;   ///< undirected edges used by three or more triangles
  size_t inconsistent_edges = 0;   ///< edges shared by two triangles that traverse it the same way
  size_t components = 0;           ///< connected components (through shared vertices)
  /// Closed, 2-manifold along every edge and consistently oriented.
  bool watertight() const {
    return boundary_edges == 0 && non_manifold_edges == 0 && inconsistent_edges == 0;
  }
};

MeshTopology mesh_topology(const Mesh& mesh);

/// Total triangle area in mm^2.
double mesh_area_mm2(const Mesh& mesh);
/// Signed enclosed volume in mm^3 (divergence theorem): positive for a closed mesh whose triangles
/// face outward. Meaningful only when the mesh is watertight.
double mesh_signed_volume_mm3(const Mesh& mesh);

/// Keeps only the connected component with the most triangles (ties: the one holding the lowest
/// vertex index); drops unreferenced vertices, keeps the order of the others and their normals.
Mesh largest_component(const Mesh& mesh);

/// Taubin lambda/mu smoothing (no shrinkage), `iterations` passes (each a lambda step then a mu
/// step of the uniform Laplacian); normals recomputed. Throws ArgumentError for iterations < 0 or
/// non-finite lambda/mu.
Mesh smooth_taubin(const Mesh& mesh, int iterations, float lambda = 0.5f, float mu = -0.53f);

/// Simplifies to about `ratio` (0 < ratio <= 1) of the triangles with meshoptimizer's
/// simplifier, keeping the topology (no holes opened); normals recomputed. Throws ArgumentError
/// on a ratio outside (0, 1].
Mesh simplify(const Mesh& mesh, float ratio);

/// Area-weighted vertex normals from the triangles. A vertex that no triangle with area touches gets
/// a zero normal.
void compute_vertex_normals(Mesh& mesh);

/// A sphere of `radius_mm` about `center_mm`: the regular icosahedron (vertices (0, +-1, +-phi) and
/// their cyclic permutations, phi the golden ratio) subdivided `subdivisions` times, each edge split
/// at its midpoint and every new vertex projected onto the sphere. Vertices are shared between
/// triangles (welded): 10 * 4^n + 2 vertices and 20 * 4^n triangles, counter-clockwise seen from
/// outside, the first 12 vertices the icosahedron's. Normals are set: the unit directions from the
/// centre, computed before scaling (so for radius 1 about the origin they equal the positions).
/// Throws ArgumentError unless 0 <= subdivisions <= 10, radius_mm is finite and > 0 and center_mm
/// is finite.
Mesh make_icosphere(int subdivisions, float radius_mm, const Eigen::Vector3f& center_mm = Eigen::Vector3f::Zero());

/// The axis-aligned box [min_mm, max_mm]: 8 vertices, vertex i taking max_mm's x where bit 0 of i is
/// set (min_mm's otherwise), y likewise from bit 1 and z from bit 2, and 12 triangles, two per face,
/// counter-clockwise seen from outside; no normals (a corner has no single one). Throws
/// ArgumentError unless both corners are finite and min_mm < max_mm on every axis.
Mesh make_box(const Eigen::Vector3f& min_mm, const Eigen::Vector3f& max_mm);

}  // namespace og
