// og::collide and the exact triangle test, against independent references: an exact edge-by-edge
// triangle test written here on int64 grid coordinates (no filter, a different algorithm from the
// library's Guigue-Devillers), point sampling of known touching configurations, closed forms for
// boxes and spheres, and brute force.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <numbers>
#include <random>
#include <set>
#include <thread>
#include <unordered_map>
#include <vector>

#include "engine/collision.h"
#include "engine/error.h"
#include "engine/isosurface.h"
#include "engine/mesh_ops.h"
#include "engine/volume_io.h"
#include "test_support.h"

namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;
using Tri = std::array<Vector3d, 3>;

// ---------------------------------------------------------------------------------------------
// Reference exact test: T and U (closed) meet iff an edge of one meets the other triangle. Integer
// grid coordinates, __int128 determinants, no floating point at all.

__extension__ typedef __int128 i128;
struct I3 {
  int64_t x, y, z;
};
I3 to_grid(const Vector3d& p) {
  return {int64_t(std::nearbyint(p.x() * 1048576.0)), int64_t(std::nearbyint(p.y() * 1048576.0)),
          int64_t(std::nearbyint(p.z() * 1048576.0))};
}
I3 operator-(const I3& a, const I3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
int sgn(i128 v) { return (v > 0) - (v < 0); }
std::array<i128, 3> cross(const I3& a, const I3& b) {
  return {i128(a.y) * b.z - i128(a.z) * b.y, i128(a.z) * b.x - i128(a.x) * b.z, i128(a.x) * b.y - i128(a.y) * b.x};
}
int o3(const I3& a, const I3& b, const I3& c, const I3& d) {
  const auto n = cross(b - a, c - a);
  const I3 e = d - a;
  return sgn(n[0] * e.x + n[1] * e.y + n[2] * e.z);
}
struct I2 {
  int64_t x, y;
};
I2 proj(const I3& p, int drop) { return drop == 0 ? I2{p.y, p.z} : drop == 1 ? I2{p.x, p.z} : I2{p.x, p.y}; }
int o2(const I2& a, const I2& b, const I2& c) {
  return sgn(i128(b.x - a.x) * (c.y - a.y) - i128(b.y - a.y) * (c.x - a.x));
}
bool between(const I2& a, const I2& p, const I2& b) {
  return std::min(a.x, b.x) <= p.x && p.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= p.y && p.y <= std::max(a.y, b.y);
}
bool seg2(const I2& a, const I2& b, const I2& c, const I2& d) {
  const int s1 = o2(c, d, a), s2 = o2(c, d, b), s3 = o2(a, b, c), s4 = o2(a, b, d);
  if (((s1 > 0 && s2 < 0) || (s1 < 0 && s2 > 0)) && ((s3 > 0 && s4 < 0) || (s3 < 0 && s4 > 0))) return true;
  return (s1 == 0 && between(c, a, d)) || (s2 == 0 && between(c, b, d)) || (s3 == 0 && between(a, c, b)) ||
         (s4 == 0 && between(a, d, b));
}
bool seg3(const I3& a, const I3& b, const I3& c, const I3& d) {
  if (o3(a, b, c, d) != 0) return false;
  for (int k = 0; k < 3; ++k)
    if (!seg2(proj(a, k), proj(b, k), proj(c, k), proj(d, k))) return false;
  return true;
}
bool seg_meets_triangle(const I3& a, const I3& b, const std::array<I3, 3>& t) {
  const auto n = cross(t[1] - t[0], t[2] - t[0]);
  if (n[0] == 0 && n[1] == 0 && n[2] == 0) {  // degenerate triangle: its edges
    for (int i = 0; i < 3; ++i)
      if (seg3(a, b, t[i], t[(i + 1) % 3])) return true;
    return false;
  }
  const int sa = o3(t[0], t[1], t[2], a), sb = o3(t[0], t[1], t[2], b);
  if (sa * sb > 0) return false;
  if (sa == 0 && sb == 0) {
    const int k = n[0] != 0 ? 0 : (n[1] != 0 ? 1 : 2);  // any axis the plane is not parallel to
    const I2 p[3] = {proj(t[0], k), proj(t[1], k), proj(t[2], k)};
    const I2 pa = proj(a, k), pb = proj(b, k);
    auto in = [&](const I2& q) {
      const int s0 = o2(p[0], p[1], q), s1 = o2(p[1], p[2], q), s2 = o2(p[2], p[0], q);
      return !((s0 > 0 || s1 > 0 || s2 > 0) && (s0 < 0 || s1 < 0 || s2 < 0));
    };
    if (in(pa) || in(pb)) return true;
    for (int i = 0; i < 3; ++i)
      if (seg2(pa, pb, p[i], p[(i + 1) % 3])) return true;
    return false;
  }
  const int s0 = o3(a, b, t[0], t[1]), s1 = o3(a, b, t[1], t[2]), s2 = o3(a, b, t[2], t[0]);
  return !((s0 > 0 || s1 > 0 || s2 > 0) && (s0 < 0 || s1 < 0 || s2 < 0));
}
bool reference_intersect(const Tri& t, const Tri& u) {
  const std::array<I3, 3> a = {to_grid(t[0]), to_grid(t[1]), to_grid(t[2])};
  const std::array<I3, 3> b = {to_grid(u[0]), to_grid(u[1]), to_grid(u[2])};
  for (int i = 0; i < 3; ++i)
    if (seg_meets_triangle(a[i], a[(i + 1) % 3], b) || seg_meets_triangle(b[i], b[(i + 1) % 3], a)) return true;
  return false;
}

// ---------------------------------------------------------------------------------------------

/// B's vertex in A's frame, evaluated in the same order as the library (so that it rounds alike).
Vector3d map(const Eigen::Isometry3d& T, const Vector3f& p) {
  const Eigen::Matrix3d& R = T.linear();
  const Vector3d t = T.translation();
  Vector3d q;
  for (int i = 0; i < 3; ++i) q[i] = R(i, 0) * double(p.x()) + R(i, 1) * double(p.y()) + R(i, 2) * double(p.z()) + t[i];
  return q;
}

Tri tri_of(const og::Mesh& m, size_t i) {
  const auto& t = m.triangles[i];
  return {m.positions_mm[t[0]].cast<double>(), m.positions_mm[t[1]].cast<double>(), m.positions_mm[t[2]].cast<double>()};
}
Tri tri_of(const og::Mesh& m, size_t i, const Eigen::Isometry3d& T) {
  const auto& t = m.triangles[i];
  return {map(T, m.positions_mm[t[0]]), map(T, m.positions_mm[t[1]]), map(T, m.positions_mm[t[2]])};
}

/// All pairs by the reference test.
std::vector<og::TrianglePair> reference_pairs(const og::Mesh& a, const og::Mesh& b, const Eigen::Isometry3d& T) {
  std::vector<og::TrianglePair> out;
  for (size_t i = 0; i < a.triangle_count(); ++i)
    for (size_t j = 0; j < b.triangle_count(); ++j)
      if (reference_intersect(tri_of(a, i), tri_of(b, j, T))) out.push_back({uint32_t(i), uint32_t(j)});
  return out;
}

Eigen::Isometry3d random_pose(std::mt19937& rng, double spread_mm) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  std::uniform_real_distribution<double> u(-spread_mm, spread_mm);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = Vector3d(u(rng), u(rng), u(rng));
  return T;
}

Eigen::Isometry3d translation(double x, double y, double z) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Vector3d(x, y, z);
  return T;
}

std::shared_ptr<og::Mesh> shared(og::Mesh m) { return std::make_shared<og::Mesh>(std::move(m)); }

/// Closest distance from p to triangle t: the plane when the projection falls inside, else the
/// nearest edge (independent of the library's Voronoi-region code).
double point_triangle_distance(const Vector3d& p, const Tri& t) {
  const Vector3d n = (t[1] - t[0]).cross(t[2] - t[0]);
  double best = INFINITY;
  if (n.squaredNorm() > 0) {
    const Vector3d q = p - n * (n.dot(p - t[0]) / n.squaredNorm());
    bool in = true;
    for (int i = 0; i < 3; ++i) in &= (t[(i + 1) % 3] - t[i]).cross(q - t[i]).dot(n) >= 0;
    if (in) best = (p - q).norm();
  }
  for (int i = 0; i < 3; ++i) {
    const Vector3d a = t[i], d = t[(i + 1) % 3] - t[i];
    const double s = d.squaredNorm() > 0 ? std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0) : 0.0;
    best = std::min(best, (p - (a + s * d)).norm());
  }
  return best;
}

}  // namespace

// ---- the triangle test ------------------------------------------------------------------------

TEST(TriangleIntersection, KnownCrossingTouchingCoplanarAndApartCases) {
  const Tri flat = {Vector3d(0, 0, 0), Vector3d(2, 0, 0), Vector3d(0, 2, 0)};
  // Crossing through the interior.
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(0.5, 0.5, -1), Vector3d(0.5, 0.5, 1), Vector3d(1.5, 0.2, 1)}));
  // A vertex touching the interior from above; then lifted by 2^-19 mm (two grid steps).
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(0.5, 0.5, 0), Vector3d(0.5, 0.5, 1), Vector3d(1, 0.2, 1)}));
  const double step = og::kCollisionGrid_mm;
  EXPECT_FALSE(og::triangles_intersect(flat, {Vector3d(0.5, 0.5, 2 * step), Vector3d(0.5, 0.5, 1), Vector3d(1, 0.2, 1)}));
  // An edge lying across the face (edge-in-plane), and one touching only the face's edge.
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(-1, 0.5, 0), Vector3d(3, 0.5, 0), Vector3d(1, 0.5, 1)}));
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(1, 1, 0), Vector3d(2, 2, 0.5), Vector3d(2, 2, -0.5)}));
  EXPECT_FALSE(og::triangles_intersect(flat, {Vector3d(1 + 2 * step, 1, 0), Vector3d(2, 2, 0.5), Vector3d(2, 2, -0.5)}));
  // Edge-edge crossing in 3D (skew edges meeting at one point).
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(1, -1, 0), Vector3d(1, 1, 1), Vector3d(1, 1, -1)}));
  // Coplanar: overlap, containment, touching at a vertex, at an edge, apart.
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(1, 1, 0), Vector3d(3, 1, 0), Vector3d(1, 3, 0)}));
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(0.2, 0.2, 0), Vector3d(0.4, 0.2, 0), Vector3d(0.2, 0.4, 0)}));
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(2, 0, 0), Vector3d(3, 0, 0), Vector3d(3, 1, 0)}));
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(2, 0, 0), Vector3d(0, 2, 0), Vector3d(2, 2, 0)}));
  EXPECT_FALSE(og::triangles_intersect(flat, {Vector3d(2 + step * 4, 0, 0), Vector3d(3, 0, 0), Vector3d(3, 1, 0)}));
  // Parallel planes 1e-5 mm apart.
  EXPECT_FALSE(og::triangles_intersect(flat, {Vector3d(0, 0, 1e-5), Vector3d(2, 0, 1e-5), Vector3d(0, 2, 1e-5)}));
  // Differences below half a grid step vanish: documented rounding.
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(0, 0, 0.4 * step), Vector3d(2, 0, 0.4 * step), Vector3d(0, 2, 0.4 * step)}));
}

TEST(TriangleIntersection, DegenerateTrianglesActAsSegmentsAndPoints) {
  const Tri flat = {Vector3d(0, 0, 0), Vector3d(2, 0, 0), Vector3d(0, 2, 0)};
  // A segment (collinear triangle) piercing the face, and one passing beside it.
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(0.5, 0.5, -1), Vector3d(0.5, 0.5, 1), Vector3d(0.5, 0.5, 0.3)}));
  EXPECT_FALSE(og::triangles_intersect(flat, {Vector3d(1.5, 1.5, -1), Vector3d(1.5, 1.5, 1), Vector3d(1.5, 1.5, 0)}));
  // A point on the face, a point just off it.
  const Vector3d p(0.5, 0.25, 0);
  EXPECT_TRUE(og::triangles_intersect(flat, {p, p, p}));
  EXPECT_FALSE(og::triangles_intersect(flat, {p + Vector3d(0, 0, 1e-5), p + Vector3d(0, 0, 1e-5), p + Vector3d(0, 0, 1e-5)}));
  // A segment lying in the plane, crossing an edge of the face from outside.
  EXPECT_TRUE(og::triangles_intersect(flat, {Vector3d(-1, 1, 0), Vector3d(0.5, 1, 0), Vector3d(0, 1, 0)}));
  EXPECT_FALSE(og::triangles_intersect(flat, {Vector3d(-1, 1, 0), Vector3d(-0.5, 1, 0), Vector3d(-0.75, 1, 0)}));
  // Two segments: crossing, collinear overlapping, collinear apart, skew.
  const Tri s = {Vector3d(0, 0, 0), Vector3d(2, 2, 0), Vector3d(1, 1, 0)};
  EXPECT_TRUE(og::triangles_intersect(s, {Vector3d(0, 2, 0), Vector3d(2, 0, 0), Vector3d(1, 1, 0)}));
  EXPECT_TRUE(og::triangles_intersect(s, {Vector3d(1.5, 1.5, 0), Vector3d(3, 3, 0), Vector3d(2, 2, 0)}));
  EXPECT_FALSE(og::triangles_intersect(s, {Vector3d(2.5, 2.5, 0), Vector3d(3, 3, 0), Vector3d(2.75, 2.75, 0)}));
  EXPECT_FALSE(og::triangles_intersect(s, {Vector3d(0, 2, 1), Vector3d(2, 0, 1), Vector3d(1, 1, 1)}));
  // Two points.
  EXPECT_TRUE(og::triangles_intersect({p, p, p}, {p, p, p}));
  const Vector3d q = p + Vector3d(1e-5, 0, 0);
  EXPECT_FALSE(og::triangles_intersect({p, p, p}, {q, q, q}));
  EXPECT_FALSE(og::triangles_intersect({p, p, p}, {q, q + Vector3d(0, 1, 0), q}));
  EXPECT_TRUE(og::triangles_intersect({p, p, p}, {q, p - Vector3d(1e-5, 0, 0), q}));
}

TEST(TriangleIntersection, AgreesWithTheEdgeReferenceOnLatticeTrianglesFullOfDegeneracies) {
  // Vertices on a 4x4x4 lattice (and flat ones on z = 0): shared vertices, collinear and coplanar
  // configurations, touching edges everywhere.
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> c(0, 3);
  std::uniform_int_distribution<int> mode(0, 3);
  size_t yes = 0, coplanar_yes = 0;
  for (int n = 0; n < 500000; ++n) {
    const int m = mode(rng);
    auto pt = [&](bool flat) { return Vector3d(c(rng) * 0.25, c(rng) * 0.25, flat ? 0.0 : c(rng) * 0.25); };
    const Tri t = {pt(m == 0), pt(m == 0), pt(m == 0)};
    const Tri u = {pt(m == 0), pt(m == 0), pt(m == 0)};
    const bool got = og::triangles_intersect(t, u), want = reference_intersect(t, u);
    ASSERT_EQ(got, want) << "case " << n << ": t = " << t[0].transpose() << " | " << t[1].transpose() << " | "
                         << t[2].transpose() << "; u = " << u[0].transpose() << " | " << u[1].transpose() << " | "
                         << u[2].transpose();
    yes += got;
    coplanar_yes += got && m == 0;
  }
  EXPECT_GT(yes, 100000u);  // both answers well represented
  EXPECT_LT(yes, 400000u);
  EXPECT_GT(coplanar_yes, 25000u);
}

TEST(TriangleIntersection, AgreesWithTheEdgeReferenceOnRandomTrianglesAndUnderSymmetries) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  size_t yes = 0;
  for (int n = 0; n < 100000; ++n) {
    Tri a, b;
    for (auto& p : a) p = Vector3d(u(rng), u(rng), u(rng));
    for (auto& p : b) p = Vector3d(u(rng), u(rng), u(rng)) * 0.7;
    const bool got = og::triangles_intersect(a, b);
    ASSERT_EQ(got, reference_intersect(a, b)) << "case " << n;
    // Swapping the triangles, reversing a winding or rotating the vertex order changes nothing.
    ASSERT_EQ(got, og::triangles_intersect(b, a));
    ASSERT_EQ(got, og::triangles_intersect({a[0], a[2], a[1]}, {b[1], b[2], b[0]}));
    yes += got;
  }
  EXPECT_GT(yes, 10000u);
  EXPECT_LT(yes, 90000u);
}

// ---- whole meshes ----------------------------------------------------------------------------

TEST(Collide, RandomSpheresAndBoxesInRandomPosesMatchBruteForceAndTheReference) {
  std::mt19937 rng(3);
  const og::Mesh sphere = og::make_icosphere(2, 1.0f);
  const og::Mesh box = og::make_box(Vector3f(-0.8f, -0.6f, -0.5f), Vector3f(0.7f, 0.5f, 0.9f));
  const og::Mesh small = og::make_icosphere(1, 0.6f, Vector3f(0.2f, 0.1f, 0.0f));
  const og::CollisionMesh cs(shared(sphere)), cb(shared(box)), cm(shared(small));
  size_t hits = 0;
  for (int n = 0; n < 60; ++n) {
    const Eigen::Isometry3d T = random_pose(rng, 1.6);
    const bool first = n % 3 == 0;
    const og::Mesh& ma = first ? sphere : box;
    const og::Mesh& mb = n % 2 ? small : box;
    const og::CollisionMesh& ca = first ? cs : cb;
    const og::CollisionMesh& cbm = n % 2 ? cm : cb;
    const og::CollisionResult r = og::collide(ca, cbm, T);
    const auto brute = og::collide_brute_force(ma, mb, T);
    const auto ref = reference_pairs(ma, mb, T);
    ASSERT_EQ(r.pairs, brute) << "pose " << n;
    ASSERT_EQ(r.pairs, ref) << "pose " << n;
    ASSERT_TRUE(std::is_sorted(r.pairs.begin(), r.pairs.end()));
    // Each pair yields at least one segment and every segment point lies on both triangles.
    std::set<std::pair<uint32_t, uint32_t>> with_segment;
    for (const auto& s : r.segments) {
      with_segment.insert({s.a, s.b});
      const Tri ta = tri_of(ma, s.a), tb = tri_of(mb, s.b, T);
      for (const Vector3d& p : {s.p0_mm, s.p1_mm}) {
        EXPECT_LT(point_triangle_distance(p, ta), 1e-5) << "pose " << n;
        EXPECT_LT(point_triangle_distance(p, tb), 1e-5) << "pose " << n;
      }
    }
    EXPECT_EQ(with_segment.size(), r.pairs.size());
    // Closed surfaces in general position meet in closed curves.
    for (const auto& line : r.polylines) {
      ASSERT_GT(line.size(), 3u) << "pose " << n;
      EXPECT_LT((line.front() - line.back()).norm(), 1e-9) << "pose " << n;
    }
    hits += !r.pairs.empty();
  }
  EXPECT_GT(hits, 20u);
  EXPECT_LT(hits, 60u);
}

TEST(Collide, OverlappingUnitBoxesGiveTheClosedFormCurveVolumeAndDepth) {
  const auto cube = shared(og::test::unit_cube());
  const og::CollisionMesh a(cube), b(cube);
  const Vector3d d(0.3, 0.45, 0.6);
  og::CollisionOptions opt;
  opt.figures = true;
  opt.volume_cell_mm = 0.05;  // column centres fall inside the overlap box's footprint exactly
  const og::CollisionResult r = og::collide(a, b, translation(d.x(), d.y(), d.z()), opt);
  // The curve: the six edges of the overlap box [d, 1]^3 where a face of A meets a face of B, each
  // as long as the overlap along the third axis: 2 * sum(1 - d_k).
  const double length = 2 * ((1 - d.x()) + (1 - d.y()) + (1 - d.z()));
  EXPECT_NEAR(r.line_length_mm, length, 1e-5);
  ASSERT_EQ(r.polylines.size(), 1u);
  EXPECT_LT((r.polylines[0].front() - r.polylines[0].back()).norm(), 1e-9);  // closed
  EXPECT_EQ(r.pairs, og::collide_brute_force(og::test::unit_cube(), og::test::unit_cube(), translation(d.x(), d.y(), d.z())));
  // Volume of the overlap box; deepest vertex: A's corner (1,1,1) in B (and B's corner d in A),
  // min_k min(d_k, 1 - d_k) from the other surface.
  EXPECT_NEAR(r.overlap_volume_mm3, (1 - d.x()) * (1 - d.y()) * (1 - d.z()), 1e-6);
  EXPECT_NEAR(r.max_penetration_mm, 0.3, 1e-5);
  EXPECT_TRUE(r.deepest_point_mm.isApprox(Vector3d(1, 1, 1), 1e-5) || r.deepest_point_mm.isApprox(d, 1e-5))
      << r.deepest_point_mm.transpose();
  // Off the column lattice the volume is within the column-spacing error: at most the footprint's
  // perimeter times the spacing times the height.
  opt.volume_cell_mm = 0.013;
  const og::CollisionResult r2 = og::collide(a, b, translation(d.x(), d.y(), d.z()), opt);
  const double bound = 2 * ((1 - d.x()) + (1 - d.y())) * opt.volume_cell_mm * (1 - d.z());
  EXPECT_NEAR(r2.overlap_volume_mm3, (1 - d.x()) * (1 - d.y()) * (1 - d.z()), bound);
}

TEST(Collide, BoxesTouchingFaceToFaceOrAlongAnEdgeFindExactlyTheSampledContactPairs) {
  // Every contact between these triangles (corners on {0, 1, 2}) contains a point of the 1/4 mm
  // lattice (the arrangement of their edges has vertices at multiples of 1/2), so the expected
  // pairs are those whose closed triangles share a lattice point.
  const og::Mesh cube = og::test::unit_cube();
  auto lattice_pairs = [&](const Eigen::Isometry3d& T) {
    auto on = [](const Vector3d& p, const Tri& t) {  // exact for these dyadic coordinates
      const Vector3d n = (t[1] - t[0]).cross(t[2] - t[0]);
      if (n.dot(p - t[0]) != 0) return false;
      for (int i = 0; i < 3; ++i)
        if ((t[(i + 1) % 3] - t[i]).cross(p - t[i]).dot(n) < 0) return false;
      return true;
    };
    std::set<og::TrianglePair> out;
    for (int x = 0; x <= 8; ++x)
      for (int y = 0; y <= 8; ++y)
        for (int z = 0; z <= 8; ++z) {
          const Vector3d p(x * 0.25, y * 0.25, z * 0.25);
          for (uint32_t i = 0; i < 12; ++i) {
            if (!on(p, tri_of(cube, i))) continue;
            for (uint32_t j = 0; j < 12; ++j)
              if (on(p, tri_of(cube, j, T))) out.insert({i, j});
          }
        }
    return std::vector<og::TrianglePair>(out.begin(), out.end());
  };
  const auto mesh = shared(cube);
  const og::CollisionMesh a(mesh), b(mesh);
  for (const Vector3d& offset : {Vector3d(1, 0, 0), Vector3d(1, 1, 0), Vector3d(1, 1, 1), Vector3d(0, 0, -1)}) {
    const Eigen::Isometry3d T = translation(offset.x(), offset.y(), offset.z());
    const og::CollisionResult r = og::collide(a, b, T);
    const auto want = lattice_pairs(T);
    EXPECT_FALSE(want.empty());
    EXPECT_EQ(r.pairs, want) << "offset " << offset.transpose();
  }
  // Face to face along x = 1: the contact square's outline is part of the curve (plus the
  // triangulation's diagonals), all in the plane x = 1.
  const og::CollisionResult r = og::collide(a, b, translation(1, 0, 0));
  for (const auto& s : r.segments) {
    EXPECT_NEAR(s.p0_mm.x(), 1.0, 1e-12);
    EXPECT_NEAR(s.p1_mm.x(), 1.0, 1e-12);
  }
  EXPECT_GE(r.line_length_mm, 4.0 - 1e-9);
  EXPECT_LE(r.line_length_mm, 4.0 + 2 * std::sqrt(2.0) + 1e-9);
}

TEST(Collide, BoxesTenNanometresApartDoNotTouchAndHalfAGridStepRoundsToContact) {
  const auto mesh = shared(og::test::unit_cube());
  const og::CollisionMesh a(mesh), b(mesh);
  EXPECT_TRUE(og::collide(a, b, translation(1 + 1e-5, 0, 0)).pairs.empty());
  EXPECT_TRUE(og::collide(a, b, translation(0.3, 0.2, 1 + 1e-5)).pairs.empty());
  // 4e-7 mm < 2^-21 mm: the rounded coordinates coincide (documented behaviour).
  EXPECT_FALSE(og::collide(a, b, translation(1 + 4e-7, 0, 0)).pairs.empty());
  // Apart or touching: no depth, no common volume.
  og::CollisionOptions opt;
  opt.figures = true;
  for (double gap : {1e-5, 0.0}) {
    const og::CollisionResult r = og::collide(a, b, translation(1 + gap, 0.2, 0.1), opt);
    EXPECT_EQ(r.max_penetration_mm, 0.0);
    EXPECT_EQ(r.overlap_volume_mm3, 0.0);
  }
}

TEST(Collide, TwoOverlappingSpheresGiveTheLensVolume) {
  // Icospheres of radius 1 whose centres are d apart: the lens of two balls, pi (4r + d)(2r - d)^2
  // / 12, shrunk like the meshes' own volumes are (inscribed polyhedra); within the column error.
  const og::Mesh s = og::make_icosphere(5, 1.0f);
  const og::CollisionMesh a(shared(s)), b(shared(s));
  const double ball = 4.0 / 3.0 * std::numbers::pi, shrink = og::mesh_signed_volume_mm3(s) / ball;
  og::CollisionOptions opt;
  opt.figures = true;
  opt.volume_cell_mm = 0.01;
  for (double d : {0.5, 1.2}) {
    const og::CollisionResult r = og::collide(a, b, translation(d * 0.6, d * 0.8, 0), opt);
    const double lens = std::numbers::pi * (4 + d) * (2 - d) * (2 - d) / 12;
    EXPECT_NEAR(r.overlap_volume_mm3, lens * shrink, 2 * (1 - shrink) * lens + 0.002) << "d " << d;
    // Deepest: the point of one sphere nearest the other's centre, |1 - d| from it, so inside by
    // 1 - |1 - d| (less the polyhedral shortfall: the vertices lie on the sphere, the faces inside).
    EXPECT_NEAR(r.max_penetration_mm, 1 - std::fabs(1 - d), 0.005) << "d " << d;
  }
}

TEST(Collide, ConcurrentQueriesFromSeveralThreadsAgree) {
  const og::CollisionMesh a(shared(og::make_icosphere(4, 5.0f)));
  const og::CollisionMesh b(shared(og::make_icosphere(3, 4.0f, Vector3f(3.0f, 1.0f, 0.5f))));
  og::CollisionOptions opt;
  opt.figures = true;
  const og::CollisionResult want = og::collide(a, b, Eigen::Isometry3d::Identity(), opt);
  ASSERT_FALSE(want.pairs.empty());
  std::vector<og::CollisionResult> got(4);
  std::vector<std::thread> threads;
  for (size_t t = 0; t < got.size(); ++t)
    threads.emplace_back([&, t] {
      for (int rep = 0; rep < 5; ++rep) got[t] = og::collide(a, b, Eigen::Isometry3d::Identity(), opt);
    });
  for (auto& t : threads) t.join();
  for (const auto& r : got) {
    EXPECT_EQ(r.pairs, want.pairs);
    EXPECT_EQ(r.line_length_mm, want.line_length_mm);
    EXPECT_EQ(r.overlap_volume_mm3, want.overlap_volume_mm3);
    EXPECT_EQ(r.max_penetration_mm, want.max_penetration_mm);
  }
}

TEST(Collide, BoxAndItsTurnedCopyMeetInTheClosedFormOctagonalCurve) {
  // B: the unit cube turned 45 degrees about its vertical axis and lifted by 0.5. Its square and
  // A's meet in a regular octagon of inradius 1/2 (side tan(22.5 deg)): the curve is four octagon
  // sides at z = 1, four at z = 0.5, and eight vertical edges of 0.5; the overlap is the octagonal
  // prism of height 0.5; no vertex of either box lies inside the other.
  const auto mesh = shared(og::test::unit_cube());
  const og::CollisionMesh a(mesh), b(mesh);
  const Eigen::Isometry3d T = translation(0.5, 0.5, 1.0) * Eigen::AngleAxisd(std::numbers::pi / 4, Vector3d::UnitZ()) * translation(-0.5, -0.5, -0.5);
  og::CollisionOptions opt;
  opt.figures = true;
  opt.volume_cell_mm = 0.004;
  const og::CollisionResult r = og::collide(a, b, T, opt);
  const double side = std::tan(std::numbers::pi / 8);
  EXPECT_NEAR(r.line_length_mm, 8 * side + 8 * 0.5, 1e-5);
  ASSERT_EQ(r.polylines.size(), 1u);
  const double octagon_area = 2 * (1 + std::sqrt(2.0)) * side * side;
  EXPECT_NEAR(r.overlap_volume_mm3, 0.5 * octagon_area, 8 * side * opt.volume_cell_mm * 0.5);
  EXPECT_EQ(r.max_penetration_mm, 0.0);
  EXPECT_EQ(r.pairs, og::collide_brute_force(og::test::unit_cube(), og::test::unit_cube(), T));
  EXPECT_EQ(r.pairs, reference_pairs(og::test::unit_cube(), og::test::unit_cube(), T));
}

TEST(Collide, SmallSphereInsideABigOneHasNoPairsButItsVolumeAndDepth) {
  const og::Mesh big = og::make_icosphere(3, 10.0f);
  const og::Mesh small = og::make_icosphere(2, 2.0f);
  const og::CollisionMesh cbig(shared(big)), csmall(shared(small));
  const Vector3d offset(1.5, -2.0, 0.7);
  og::CollisionOptions opt;
  opt.figures = true;
  opt.volume_cell_mm = 0.02;
  const double small_volume = og::mesh_signed_volume_mm3(small);
  // Depth by brute force: each small-sphere vertex against every big-sphere triangle.
  double depth = 0;
  for (const auto& p : small.positions_mm) {
    const Vector3d q = p.cast<double>() + offset;
    double d = INFINITY;
    for (size_t t = 0; t < big.triangle_count(); ++t) d = std::min(d, point_triangle_distance(q, tri_of(big, t)));
    depth = std::max(depth, d);
  }
  for (int order = 0; order < 2; ++order) {
    // order 0: A = big, B = small moved by the offset; order 1: the converse.
    const og::CollisionResult r = order == 0 ? og::collide(cbig, csmall, translation(offset.x(), offset.y(), offset.z()), opt)
                                             : og::collide(csmall, cbig, translation(-offset.x(), -offset.y(), -offset.z()), opt);
    EXPECT_TRUE(r.pairs.empty());
    EXPECT_TRUE(r.polylines.empty());
    EXPECT_NEAR(r.overlap_volume_mm3, small_volume, 0.01 * small_volume) << "order " << order;
    EXPECT_NEAR(r.max_penetration_mm, depth, 1e-5) << "order " << order;
  }
}

/// A closed convex mesh as half-spaces (outward planes n . x <= d), in A's frame: inside tests and
/// the interval of a vertical line inside it, independent of the library's ray parity and columns.
struct ConvexRef {
  std::vector<Vector3d> n;
  std::vector<double> d;
  std::vector<Tri> tris;
  ConvexRef(const og::Mesh& m, size_t first_tri, size_t end_tri, const Eigen::Isometry3d& T) {
    for (size_t t = first_tri; t < end_tri; ++t) {
      const Tri x = tri_of(m, t, T);
      const Vector3d nn = (x[1] - x[0]).cross(x[2] - x[0]).normalized();
      n.push_back(nn), d.push_back(nn.dot(x[0])), tris.push_back(x);
    }
  }
  bool inside(const Vector3d& p) const {
    for (size_t i = 0; i < n.size(); ++i)
      if (n[i].dot(p) > d[i]) return false;
    return true;
  }
  double distance(const Vector3d& p) const {
    double best = INFINITY;
    for (const Tri& t : tris) best = std::min(best, point_triangle_distance(p, t));
    return best;
  }
  /// The interval [lo, hi] of the vertical line (x, y) inside; false when it misses.
  bool interval(double x, double y, double& lo, double& hi) const {
    lo = -INFINITY, hi = INFINITY;
    for (size_t i = 0; i < n.size(); ++i) {
      const double rest = d[i] - n[i].x() * x - n[i].y() * y;
      if (n[i].z() > 1e-12) hi = std::min(hi, rest / n[i].z());
      else if (n[i].z() < -1e-12) lo = std::max(lo, rest / n[i].z());
      else if (rest < 0) return false;
    }
    return lo < hi;
  }
};

TEST(Collide, FiguresOfABoxAndTwoSpheresMatchTheConvexReferenceInRandomPoses) {
  // B is two disjoint convex pieces in one mesh, so a query meets a piece that crosses A, a piece
  // wholly inside A (no pairs: decided as a whole) and a piece outside, in both roles.
  const og::Mesh box = og::make_box(Vector3f(-0.8f, -0.6f, -0.5f), Vector3f(0.7f, 0.5f, 0.9f));
  og::Mesh two = og::make_icosphere(2, 0.35f, Vector3f(-0.4f, 0.0f, 0.1f));
  const size_t first_end = two.triangle_count();
  {
    const og::Mesh second = og::make_icosphere(2, 0.3f, Vector3f(0.5f, 0.2f, -0.1f));
    const uint32_t offset = uint32_t(two.vertex_count());
    for (const auto& p : second.positions_mm) two.positions_mm.push_back(p);
    for (const auto& nn : second.normals) two.normals.push_back(nn);
    for (auto t : second.triangles) two.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
  }
  const og::CollisionMesh cbox(shared(box)), ctwo(shared(two));
  std::mt19937 rng(11);
  og::CollisionOptions opt;
  opt.figures = true;
  opt.volume_cell_mm = 0.02;
  int overlapping = 0, enclosed = 0;
  for (int n = 0; n < 24; ++n) {
    const bool box_first = n % 2 == 0;
    const Eigen::Isometry3d T = random_pose(rng, 0.5);
    const og::Mesh& ma = box_first ? box : two;
    const og::Mesh& mb = box_first ? two : box;
    const og::CollisionResult r = og::collide(box_first ? cbox : ctwo, box_first ? ctwo : cbox, T, opt);
    // The convex pieces in A's frame.
    const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
    const ConvexRef rbox(box, 0, box.triangle_count(), box_first ? I : T);
    const ConvexRef s1(two, 0, first_end, box_first ? T : I), s2(two, first_end, two.triangle_count(), box_first ? T : I);
    auto in_two = [&](const Vector3d& p) { return s1.inside(p) || s2.inside(p); };
    auto two_distance = [&](const Vector3d& p) { return std::min(s1.distance(p), s2.distance(p)); };
    double depth = 0;
    for (int side = 0; side < 2; ++side) {
      const og::Mesh& m = side == 0 ? ma : mb;
      for (const auto& p : m.positions_mm) {
        const Vector3d q = side == 0 ? p.cast<double>() : map(T, p);
        const bool q_on_box = (side == 0) == box_first;
        if (q_on_box ? in_two(q) : rbox.inside(q)) depth = std::max(depth, q_on_box ? two_distance(q) : rbox.distance(q));
      }
    }
    EXPECT_NEAR(r.max_penetration_mm, depth, 1e-5) << "pose " << n;
    // Volume over the same columns, ((i + 1/2) h, (j + 1/2) h).
    const double h = opt.volume_cell_mm;
    double volume = 0;
    for (long i = long(std::floor(-3 / h)); i < long(3 / h); ++i)
      for (long j = long(std::floor(-3 / h)); j < long(3 / h); ++j) {
        const double x = (double(i) + 0.5) * h, y = (double(j) + 0.5) * h;
        double lo, hi, lo2, hi2;
        if (!rbox.interval(x, y, lo, hi)) continue;
        for (const ConvexRef* sphere : {&s1, &s2})  // disjoint: the two parts add
          if (sphere->interval(x, y, lo2, hi2)) volume += std::max(0.0, std::min(hi, hi2) - std::max(lo, lo2)) * h * h;
      }
    EXPECT_NEAR(r.overlap_volume_mm3, volume, 1e-6 + 1e-5 * volume) << "pose " << n;
    overlapping += !r.pairs.empty();
    // A sphere wholly inside the box (its patch has no pair to decide it).
    for (size_t first : {size_t(0), first_end}) {
      bool all_in = true;
      for (size_t t = first; t < (first == 0 ? first_end : two.triangle_count()); ++t)
        for (uint32_t v : two.triangles[t]) all_in &= rbox.inside(box_first ? map(T, two.positions_mm[v]) : two.positions_mm[v].cast<double>());
      enclosed += all_in;
    }
  }
  EXPECT_GT(overlapping, 8);
  EXPECT_GT(enclosed, 2);
}

TEST(Collide, ResultsDoNotDependOnTheThreadCount) {
  const og::Mesh sphere = og::make_icosphere(4, 5.0f);
  const og::Mesh other = og::make_icosphere(3, 4.0f, Vector3f(3.0f, 1.0f, 0.5f));
  const og::CollisionMesh a(shared(sphere)), b(shared(other));
  std::mt19937 rng(5);
  const Eigen::Isometry3d T = random_pose(rng, 0.5);
  og::CollisionOptions opt;
  opt.figures = true;
  opt.threads = 1;
  const og::CollisionResult one = og::collide(a, b, T, opt);
  ASSERT_GT(one.pairs.size(), 100u);
  for (int threads : {2, 3, 8}) {
    opt.threads = threads;
    const og::CollisionResult r = og::collide(a, b, T, opt);
    EXPECT_EQ(r.pairs, one.pairs);
    ASSERT_EQ(r.segments.size(), one.segments.size());
    for (size_t i = 0; i < r.segments.size(); ++i) {
      EXPECT_EQ(r.segments[i].p0_mm, one.segments[i].p0_mm);
      EXPECT_EQ(r.segments[i].p1_mm, one.segments[i].p1_mm);
    }
    EXPECT_EQ(r.line_length_mm, one.line_length_mm);
    EXPECT_EQ(r.overlap_volume_mm3, one.overlap_volume_mm3);
    EXPECT_EQ(r.max_penetration_mm, one.max_penetration_mm);
  }
  EXPECT_EQ(one.pairs, og::collide_brute_force(sphere, other, T));
}

TEST(Collide, InvalidInputsThrowArgumentError) {
  og::Mesh bad = og::test::unit_cube();
  bad.positions_mm[3].x() = std::nanf("");
  EXPECT_THROW(og::CollisionMesh{shared(bad)}, og::ArgumentError);
  bad = og::test::unit_cube();
  bad.positions_mm[3].z() = 2e5f;
  EXPECT_THROW(og::CollisionMesh{shared(bad)}, og::ArgumentError);
  bad = og::test::unit_cube();
  bad.triangles[2][1] = 8;
  EXPECT_THROW(og::CollisionMesh{shared(bad)}, og::ArgumentError);
  EXPECT_THROW(og::CollisionMesh{nullptr}, og::ArgumentError);

  const auto mesh = shared(og::test::unit_cube());
  const og::CollisionMesh a(mesh), b(mesh);
  Eigen::Isometry3d scaled = Eigen::Isometry3d::Identity();
  scaled.linear() *= 1.01;
  EXPECT_THROW(og::collide(a, b, scaled), og::ArgumentError);
  Eigen::Isometry3d mirror = Eigen::Isometry3d::Identity();
  mirror.linear()(0, 0) = -1;
  EXPECT_THROW(og::collide(a, b, mirror), og::ArgumentError);
  Eigen::Isometry3d nan = Eigen::Isometry3d::Identity();
  nan.translation().x() = NAN;
  EXPECT_THROW(og::collide(a, b, nan), og::ArgumentError);
  EXPECT_THROW(og::collide(a, b, translation(2e5, 0, 0)), og::ArgumentError);
  EXPECT_THROW(og::collide_brute_force(og::test::unit_cube(), og::test::unit_cube(), scaled), og::ArgumentError);
  og::CollisionOptions opt;
  opt.figures = true;
  opt.volume_cell_mm = 0;
  EXPECT_THROW(og::collide(a, b, Eigen::Isometry3d::Identity(), opt), og::ArgumentError);
  const Tri t = {Vector3d(0, 0, 0), Vector3d(1, 0, 0), Vector3d(0, 1, 0)};
  EXPECT_THROW(og::triangles_intersect(t, {Vector3d(NAN, 0, 0), Vector3d(1, 0, 0), Vector3d(0, 1, 0)}), og::ArgumentError);
  EXPECT_THROW(og::triangles_intersect(t, {Vector3d(1e6, 0, 0), Vector3d(1, 0, 0), Vector3d(0, 1, 0)}), og::ArgumentError);
  // A rotation within the tolerance is accepted.
  Eigen::Isometry3d almost = Eigen::Isometry3d::Identity();
  almost.linear()(0, 0) = 1 + 1e-7;
  EXPECT_NO_THROW(og::collide(a, b, almost));
}

TEST(Collide, EmptyMeshesMeetNothing) {
  const og::CollisionMesh empty(shared(og::Mesh{}));
  const og::CollisionMesh cube(shared(og::test::unit_cube()));
  og::CollisionOptions opt;
  opt.figures = true;
  EXPECT_TRUE(og::collide(empty, cube, Eigen::Isometry3d::Identity(), opt).pairs.empty());
  EXPECT_TRUE(og::collide(cube, empty, Eigen::Isometry3d::Identity(), opt).pairs.empty());
  EXPECT_EQ(empty.node_count(), 0u);
}

// ---- the sample --------------------------------------------------------------------------------

TEST(CollideOnSample, MaxillaLikeBlockPushedIntoTheRestMatchesHashedBruteForce) {
  OG_REQUIRE_SAMPLE(path);
  const og::Volume ct = og::read_inv3(path);
  // A Le Fort I-like split of the bone: "maxilla" = voxels below z = 26 mm in the maxilla's box,
  // "skull" = every other voxel; each closed by marching cubes. The maxilla is then pushed 2 mm up.
  og::Volume maxilla = ct, skull = ct;
  for (int k = 0; k < ct.dims[2]; ++k)
    for (int j = 0; j < ct.dims[1]; ++j)
      for (int i = 0; i < ct.dims[0]; ++i) {
        const Vector3d p = ct.position_mm(i, j, k);
        const bool in = p.z() < 26.0 && p.x() > 64 && p.x() < 186 && p.y() > -222 && p.y() < -134;
        (in ? skull : maxilla).voxels[ct.index(i, j, k)] = -1000;
      }
  const auto mesh_skull = shared(og::extract_isosurface(skull));
  const auto mesh_maxilla = shared(og::extract_isosurface(maxilla));
  ASSERT_GT(mesh_maxilla->triangle_count(), 5000u);
  const og::CollisionMesh a(mesh_skull), b(mesh_maxilla);
  const Eigen::Isometry3d T = translation(0, 0, 2);
  og::CollisionOptions opt;
  opt.figures = true;
  const og::CollisionResult r = og::collide(a, b, T, opt);
  ASSERT_GT(r.pairs.size(), 500u);

  // Reference: B's triangles in a 1 mm spatial hash, each A triangle tested against the B
  // triangles of the cells its box covers (box prefilter, then the reference exact test).
  const og::Mesh& ma = *mesh_skull;
  const og::Mesh& mb = *mesh_maxilla;
  struct Box {
    Vector3d lo, hi;
  };
  auto box_of = [](const Tri& t) {
    return Box{t[0].cwiseMin(t[1]).cwiseMin(t[2]), t[0].cwiseMax(t[1]).cwiseMax(t[2])};
  };
  std::vector<Tri> tb(mb.triangle_count());
  std::vector<Box> bb(mb.triangle_count());
  Box all{Vector3d::Constant(INFINITY), Vector3d::Constant(-INFINITY)};
  std::unordered_map<int64_t, std::vector<uint32_t>> cells;
  auto key = [](int64_t x, int64_t y, int64_t z) { return (x * 4096 + y) * 4096 + z; };
  for (size_t j = 0; j < mb.triangle_count(); ++j) {
    tb[j] = tri_of(mb, j, T);
    bb[j] = box_of(tb[j]);
    all.lo = all.lo.cwiseMin(bb[j].lo), all.hi = all.hi.cwiseMax(bb[j].hi);
    for (int64_t x = int64_t(std::floor(bb[j].lo.x())); x <= int64_t(std::floor(bb[j].hi.x())); ++x)
      for (int64_t y = int64_t(std::floor(bb[j].lo.y())); y <= int64_t(std::floor(bb[j].hi.y())); ++y)
        for (int64_t z = int64_t(std::floor(bb[j].lo.z())); z <= int64_t(std::floor(bb[j].hi.z())); ++z)
          cells[key(x + 2048, y + 2048, z + 2048)].push_back(uint32_t(j));
  }
  std::vector<og::TrianglePair> want;
  std::vector<uint32_t> seen(mb.triangle_count(), UINT32_MAX);
  const double pad = 1e-5;
  for (size_t i = 0; i < ma.triangle_count(); ++i) {
    const Tri ta = tri_of(ma, i);
    const Box ba = box_of(ta);
    if ((ba.lo.array() > all.hi.array() + pad).any() || (ba.hi.array() < all.lo.array() - pad).any()) continue;
    std::vector<uint32_t> cand;
    for (int64_t x = int64_t(std::floor(ba.lo.x() - pad)); x <= int64_t(std::floor(ba.hi.x() + pad)); ++x)
      for (int64_t y = int64_t(std::floor(ba.lo.y() - pad)); y <= int64_t(std::floor(ba.hi.y() + pad)); ++y)
        for (int64_t z = int64_t(std::floor(ba.lo.z() - pad)); z <= int64_t(std::floor(ba.hi.z() + pad)); ++z) {
          const auto it = cells.find(key(x + 2048, y + 2048, z + 2048));
          if (it == cells.end()) continue;
          for (uint32_t j : it->second)
            if (seen[j] != i) seen[j] = uint32_t(i), cand.push_back(j);
        }
    std::sort(cand.begin(), cand.end());
    for (uint32_t j : cand) {
      if ((ba.lo.array() > bb[j].hi.array() + pad).any() || (ba.hi.array() < bb[j].lo.array() - pad).any()) continue;
      if (reference_intersect(ta, tb[j])) want.push_back({uint32_t(i), j});
    }
  }
  EXPECT_EQ(r.pairs, want);
  // Every pair gives a segment; the curves are closed loops on closed meshes.
  EXPECT_GE(r.segments.size(), r.pairs.size());
  EXPECT_GT(r.line_length_mm, 10.0);
  // The blocks overlap by the lift minus the gap between the two caps: the depth is below 2 mm
  // plus a voxel, the volume positive and below the maxilla's volume.
  EXPECT_GT(r.max_penetration_mm, 0.1);
  EXPECT_LT(r.max_penetration_mm, 2.0 + 1.5);
  EXPECT_GT(r.overlap_volume_mm3, 1.0);
  EXPECT_LT(r.overlap_volume_mm3, og::mesh_signed_volume_mm3(mb));
}
