#pragma once
// Exact collision between two rigid triangle meshes in any relative pose.
//
// A CollisionMesh is built once per mesh (a bounding-volume hierarchy in the mesh's own frame);
// a query takes the rigid transform between the two meshes' frames, so moving a mesh never
// rebuilds anything. Every triangle pair whose closed triangles share at least one point is found:
// crossing, touching at a vertex or an edge, and coplanar overlap all count.
//
// Exactness: the predicates are evaluated exactly on coordinates rounded to a grid of
// kCollisionGrid_mm (2^-20 mm, about 1 nm). A's vertices are rounded in A's frame; B's vertices are
// first mapped into A's frame by T_a_b (double precision), then rounded. On those rounded
// coordinates every decision (orientation of four points, of three points in a plane) is exact
// integer arithmetic, so the answer does not depend on evaluation order or on the traversal, and
// any exact reference given the same rounded coordinates (collide_brute_force(), CGAL's exact
// predicates) finds the same pairs.
//
// Cost: a query maps every vertex of B into A's frame (O(|B|), in parallel), then descends both
// hierarchies; pass the smaller (moving) mesh as B. The parallel parts run on a small persistent
// thread pool; the result does not depend on the thread count.
//
// Figures (CollisionOptions::figures) assume closed, consistently oriented meshes (marching cubes
// output). On an open mesh the inside test (ray parity) and the winding numbers of the volume
// integration are not meaningful: the figures are then undefined (but finite); pairs and
// segments do not depend on closedness.
//
// Frames: results are in A's frame. Units: millimetres.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "engine/mesh.h"

namespace og {

/// The grid the coordinates are rounded to before the exact predicates (mm): 2^-20 mm.
inline constexpr double kCollisionGrid_mm = 1.0 / 1048576.0;
/// Largest |coordinate| (mm) a collision query accepts after the transform (keeps the integer
/// arithmetic exact); beyond it the query throws og::ArgumentError.
inline constexpr double kCollisionMaxCoordinate_mm = 1.0e5;

/// A mesh with its bounding-volume hierarchy, in the mesh's own frame. Immutable after
/// construction; safe to query from several threads at once.
class CollisionMesh {
 public:
  /// Builds the hierarchy (the mesh is shared, not copied; it must not change afterwards). Throws
  /// og::ArgumentError when the mesh is null, a vertex is not finite or beyond
  /// kCollisionMaxCoordinate_mm, or a triangle index is out of range.
  explicit CollisionMesh(std::shared_ptr<const Mesh> mesh);
  ~CollisionMesh();
  CollisionMesh(CollisionMesh&&) noexcept;
  CollisionMesh& operator=(CollisionMesh&&) noexcept;

  const Mesh& mesh() const;  ///< the mesh it was built on
  size_t node_count() const;  ///< nodes of the hierarchy (0 for a mesh without triangles)

  struct Impl;                                      ///< internals (engine/src/collision_internal.h)
  const Impl& impl() const { return *impl_; }       ///< for the engine's own collision code

 private:
  std::unique_ptr<Impl> impl_;
};

/// One intersecting triangle pair: triangle `a` of mesh A and triangle `b` of mesh B.
struct TrianglePair {
  uint32_t a = 0, b = 0;
  friend bool operator==(const TrianglePair& x, const TrianglePair& y) { return x.a == y.a && x.b == y.b; }
  friend bool operator<(const TrianglePair& x, const TrianglePair& y) {
    return x.a != y.a ? x.a < y.a : x.b < y.b;
  }
};

/// Where two triangles meet: a segment (a point when p0 == p1: a touching vertex or crossing edges),
/// in A's frame, mm. Coplanar pairs give the boundary edges of their overlap polygon, one segment
/// per edge. Constructed in double from the rounded coordinates (which pair meets is exact, the
/// points are within ~1e-12 relative).
struct IntersectionSegment {
  Eigen::Vector3d p0_mm, p1_mm;
  uint32_t a = 0, b = 0;  ///< the triangle pair it comes from
  bool coplanar = false;  ///< an edge of a coplanar pair's overlap polygon
};

struct CollisionOptions {
  bool segments = true;    ///< compute intersection segments, polylines and their length
  bool figures = false;    ///< also penetration depth and overlap volume (slower; see below)
  double volume_cell_mm = 0.1;  ///< column spacing of the overlap-volume integration (figures; > 0)
  int threads = 0;         ///< <= 0: all hardware threads
};

struct CollisionResult {
  std::vector<TrianglePair> pairs;               ///< every intersecting pair, sorted by (a, b)
  std::vector<IntersectionSegment> segments;     ///< one or more per pair (options.segments)
  /// The segments chained into polylines: endpoints within 1e-9 mm welded, a segment repeated by
  /// two pairs (along a shared edge) taken once, chains broken at junctions (degree != 2); a closed
  /// loop repeats its first point at the end. Zero-length segments appear only as one-point
  /// polylines, where they touch no other segment. A's frame, mm.
  std::vector<std::vector<Eigen::Vector3d>> polylines;
  double line_length_mm = 0;                     ///< total length of the polylines
  // options.figures only:
  /// Largest distance from a point of one mesh lying inside the other to the other's surface (mm),
  /// over A's vertices inside B and B's vertices inside A; 0 when none. Inside: exact ray parity
  /// on the rounded coordinates (three rays, majority) at one vertex of each patch of the surface
  /// between the intersection curves, or of each group of vertices along a patch's curve; a
  /// vertex on the other surface counts as outside (its depth is 0).
  double max_penetration_mm = 0;
  /// The vertex where it is reached (A's frame; ties: A before B, then the lower vertex index).
  Eigen::Vector3d deepest_point_mm{0, 0, 0};
  /// Volume inside both closed meshes (mm^3), integrated along z over columns volume_cell_mm apart
  /// at ((i + 1/2) h, (j + 1/2) h) in A's frame (exact along each column; the error comes from the
  /// column spacing only: at most about the overlap's footprint perimeter x h x its height).
  double overlap_volume_mm3 = 0;
  bool intersecting() const { return !pairs.empty(); }
};

/// Everything where mesh A (its own frame) and mesh B (mapped into A's frame by T_a_b) meet.
/// Throws og::ArgumentError when T_a_b is not finite or not a rigid transform (|R^T R - I| > 1e-6
/// or det R <= 0), takes a vertex beyond kCollisionMaxCoordinate_mm, or (figures) when
/// volume_cell_mm is not finite and positive.
CollisionResult collide(const CollisionMesh& a, const CollisionMesh& b, const Eigen::Isometry3d& T_a_b,
                        const CollisionOptions& options = {});

/// Reference: tests every triangle of A against every triangle of B with the same exact test,
/// sorted by (a, b). Quadratic; for tests on small meshes. Throws like collide() and on invalid
/// meshes like CollisionMesh.
std::vector<TrianglePair> collide_brute_force(const Mesh& a, const Mesh& b, const Eigen::Isometry3d& T_a_b);

/// The exact closed-triangle test on two triangles already in one frame (each vertex rounded to
/// kCollisionGrid_mm first). True when they share at least one point. Zero-area triangles count as
/// the segment or point they are. Throws og::ArgumentError on a vertex that is not finite or
/// beyond kCollisionMaxCoordinate_mm.
bool triangles_intersect(const std::array<Eigen::Vector3d, 3>& t, const std::array<Eigen::Vector3d, 3>& u);

}  // namespace og
