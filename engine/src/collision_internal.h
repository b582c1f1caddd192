#pragma once
// Internals of engine/collision.h shared by the collision_*.cpp files: points on the 2^-20 mm grid,
// the exact orientation predicates (double filter, __int128 fallback), the closed
// triangle-triangle test and the construction of where two triangles meet, and the hierarchy.
//
// Bounds (why the integer arithmetic is exact): a grid coordinate is an integer number of grid
// units, |x| <= 2^37 units (131072 mm; queries accept 1e5 mm). A difference of two is < 2^38, so it
// is exact in double and in int64. orient3d is c . (a x b) with a, b, c differences: each 2x2 minor
// is < 2 * 2^76 = 2^77, each product with a third difference < 2^115 and the sum < 2^117 < 2^127.
// orient2d is a 2x2 determinant of differences: < 2^77. In double the differences are exact and the
// error of the products and sums is bounded by Shewchuk's first-stage bounds (7 + 56e)e and
// (3 + 16e)e times the permanent (e = 2^-53; the values stay far above the underflow range since a
// non-zero difference is >= 2^-20 mm), so a filtered sign is the exact sign; otherwise the exact
// integer determinant decides.
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "engine/collision.h"

namespace og::col {

/// A point (mm). On the grid when it comes from round_point(): every coordinate a multiple of 2^-20.
struct P3 {
  double x = 0, y = 0, z = 0;
  double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
};

inline constexpr double kUnitsPerMm = 1048576.0;       ///< 2^20 grid units per mm
inline constexpr double kMmPerUnit = 1.0 / 1048576.0;  ///< exact
inline constexpr double kEps = 0x1p-53;
inline constexpr double kO3dErrBound = (7.0 + 56.0 * kEps) * kEps;
inline constexpr double kO2dErrBound = (3.0 + 16.0 * kEps) * kEps;

/// The nearest grid point to x_mm (ties to even). Requires |x_mm| < 2^31 (checked by the callers).
inline double round_to_grid(double x_mm) {
  constexpr double kMagic = 6755399441055744.0;  // 1.5 * 2^52: adding it rounds to an integer
  const double u = x_mm * kUnitsPerMm + kMagic;  // exact product; the sum rounds (IEEE, no fast-math)
  return (u - kMagic) * kMmPerUnit;
}

/// Exact signs (int128) of the determinants below, for points on the grid.
int orient3d_exact(const P3& p, const P3& q, const P3& r, const P3& s);
int orient2d_exact(double ax, double ay, double bx, double by, double cx, double cy);

/// Sign of det[q - p, r - p, s - p]: +1 when s lies on the side of plane (p, q, r) that its
/// right-hand normal (q - p) x (r - p) points to, -1 on the other side, 0 on the plane. Exact for
/// points on the grid.
inline int orient3d(const P3& p, const P3& q, const P3& r, const P3& s) {
  const double ax = q.x - p.x, ay = q.y - p.y, az = q.z - p.z;
  const double bx = r.x - p.x, by = r.y - p.y, bz = r.z - p.z;
  const double cx = s.x - p.x, cy = s.y - p.y, cz = s.z - p.z;
  const double aybz = ay * bz, azby = az * by, azbx = az * bx, axbz = ax * bz, axby = ax * by, aybx = ay * bx;
  const double det = cx * (aybz - azby) + cy * (azbx - axbz) + cz * (axby - aybx);
  const double perm = std::fabs(cx) * (std::fabs(aybz) + std::fabs(azby)) +
                      std::fabs(cy) * (std::fabs(azbx) + std::fabs(axbz)) +
                      std::fabs(cz) * (std::fabs(axby) + std::fabs(aybx));
  const double bound = kO3dErrBound * perm;
  if (det > bound) return 1;
  if (det < -bound) return -1;
  if (perm == 0) return 0;  // every term is zero, so is the exact determinant
  return orient3d_exact(p, q, r, s);
}

/// Sign of (a - c) x (b - c) in 2D: +1 when a, b, c turn counter-clockwise. Exact on the grid.
inline int orient2d(double ax, double ay, double bx, double by, double cx, double cy) {
  const double l = (ax - cx) * (by - cy), r = (ay - cy) * (bx - cx);
  const double det = l - r, bound = kO2dErrBound * (std::fabs(l) + std::fabs(r));
  if (det > bound) return 1;
  if (det < -bound) return -1;
  if (l == 0 && r == 0) return 0;
  return orient2d_exact(ax, ay, bx, by, cx, cy);
}

/// A triangle's plane, cached for the side tests of many points: side(s) == orient3d(p0, p1, p2, s).
struct TriPlane {
  P3 p0, p1, p2;
  double nx = 0, ny = 0, nz = 0;  ///< (p1 - p0) x (p2 - p0), rounded
  double mx = 0, my = 0, mz = 0;  ///< the magnitudes of the minors' two products, summed (filter)
  void set(const P3& a, const P3& b, const P3& c) {
    p0 = a, p1 = b, p2 = c;
    const double ax = b.x - a.x, ay = b.y - a.y, az = b.z - a.z;
    const double bx = c.x - a.x, by = c.y - a.y, bz = c.z - a.z;
    const double aybz = ay * bz, azby = az * by, azbx = az * bx, axbz = ax * bz, axby = ax * by, aybx = ay * bx;
    nx = aybz - azby, ny = azbx - axbz, nz = axby - aybx;
    mx = std::fabs(aybz) + std::fabs(azby), my = std::fabs(azbx) + std::fabs(axbz), mz = std::fabs(axby) + std::fabs(aybx);
  }
  /// The determinant in double (for constructions) and its exact sign.
  int side(const P3& s, double& det) const {
    const double cx = s.x - p0.x, cy = s.y - p0.y, cz = s.z - p0.z;
    det = cx * nx + cy * ny + cz * nz;
    const double perm = std::fabs(cx) * mx + std::fabs(cy) * my + std::fabs(cz) * mz;
    const double bound = kO3dErrBound * perm;
    if (det > bound) return 1;
    if (det < -bound) return -1;
    if (perm == 0) return 0;
    return orient3d_exact(p0, p1, p2, s);
  }
};

/// The exact closed-triangle test on grid points. With planes given, tp/up are the planes of t/u
/// (saves recomputing them).
bool tri_tri_intersect(const P3* const t[3], const P3* const u[3], const TriPlane& tp, const TriPlane& up);
bool tri_tri_intersect(const P3* const t[3], const P3* const u[3]);

/// Where two intersecting triangles meet (call only when tri_tri_intersect() is true): appends the
/// segment (non-coplanar: one segment, possibly a point) or the edges of the overlap polygon
/// (coplanar) to `out` as pairs of points. Returns true for the coplanar case.
bool tri_tri_construct(const P3* const t[3], const P3* const u[3], std::vector<std::array<P3, 2>>& out);

/// Closest point to p on triangle (a, b, c) (any shape, degenerate included), Ericson's regions.
P3 closest_point_on_triangle(const P3& p, const P3& a, const P3& b, const P3& c);

/// A node of the bounding-volume hierarchy: a float box (holding the float vertices exactly) and
/// either two children (count == 0: left is the next node, right at `index`) or a leaf (count
/// triangles from `index` in the leaf-ordered triangle list).
struct Node {
  float lo[3], hi[3];
  uint32_t index;
  uint32_t count;
};

}  // namespace og::col

namespace og {

struct CollisionMesh::Impl {
  std::shared_ptr<const Mesh> mesh;
  std::vector<col::Node> nodes;
  std::vector<uint32_t> leaf_tri;                  ///< leaf order -> triangle id in mesh
  std::vector<std::array<uint32_t, 3>> leaf_vtx;   ///< leaf order -> its vertex ids
  std::vector<col::P3> grid_mm;                    ///< vertices rounded to the grid in the mesh's own frame
  std::vector<uint32_t> vtx_tri_start, vtx_tri;    ///< vertex -> triangles (CSR), for the figures
  std::vector<uint32_t> comp_of_vtx;               ///< vertex -> connected component (figures)
  std::vector<uint32_t> comp_start, comp_vtx;      ///< component -> its vertices, ascending (CSR)
};

namespace col {

/// The rigid map of a query: p_a = R p_b + t, in double, evaluated by one out-of-line function so
/// that every caller (query, brute force, figures) gets bit-identical results.
struct Motion {
  double r[3][3];
  double t[3];
};
Motion make_motion(const Eigen::Isometry3d& T_a_b);  ///< validates (rigid, finite)
/// Maps points [begin, end) of `src` by m and rounds them to the grid; throws ArgumentError when a
/// result is not finite or beyond kCollisionMaxCoordinate_mm.
void map_and_round(const Motion& m, const Eigen::Vector3f* src, size_t begin, size_t end, P3* dst);
/// The mapped point, not rounded.
P3 map_point(const Motion& m, const P3& p);

/// State of one query shared with the figures.
struct Query {
  const CollisionMesh::Impl* a = nullptr;
  const CollisionMesh::Impl* b = nullptr;
  Motion m;                       ///< A <- B
  std::vector<P3> b_grid_mm;      ///< B's vertices mapped into A's frame and rounded
  int threads = 1;
};

/// Runs fn(worker) for worker in [0, n) on a persistent pool (the caller is worker 0) and returns
/// when all have; rethrows the first exception. A caller that finds the pool busy (another query)
/// runs the shares itself in order, so fn must not assume its shares run at the same time.
void run_workers(int n, const std::function<void(int)>& fn);

/// Fills max_penetration_mm, deepest_point_mm and overlap_volume_mm3 (options.figures).
void compute_figures(const Query& q, const CollisionOptions& options, CollisionResult& result);

}  // namespace col
}  // namespace og
