// Mesh measurements and clean-up against closed forms, so every expected number comes from
// geometry, not from the code under test: octahedra and UV spheres built here, boxes and
// icospheres from og::make_box and og::make_icosphere, which are first checked themselves against
// closed forms (counts, radii, edge lengths, exact box area and volume).
#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include <Eigen/Geometry>

#include "engine/error.h"
#include "engine/mesh.h"
#include "engine/mesh_ops.h"
#include "test_support.h"

namespace {

using og::test::unit_cube;

/// Regular octahedron with vertices at distance r on the axes.
og::Mesh octahedron(float r) {
  og::Mesh m;
  m.positions_mm = {{r, 0, 0}, {-r, 0, 0}, {0, r, 0}, {0, -r, 0}, {0, 0, r}, {0, 0, -r}};
  m.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  return m;
}

/// UV sphere: `rings` latitude bands, `segments` longitudes, poles as single vertices.
og::Mesh uv_sphere(uint32_t rings, uint32_t segments, float radius) {
  og::Mesh m;
  m.positions_mm.emplace_back(0.0f, 0.0f, radius);
  for (uint32_t r = 1; r < rings; ++r) {
    const double theta = std::numbers::pi * r / rings;
    for (uint32_t s = 0; s < segments; ++s) {
      const double phi = 2.0 * std::numbers::pi * s / segments;
      m.positions_mm.emplace_back(float(radius * std::sin(theta) * std::cos(phi)),
                                  float(radius * std::sin(theta) * std::sin(phi)), float(radius * std::cos(theta)));
    }
  }
  m.positions_mm.emplace_back(0.0f, 0.0f, -radius);
  const uint32_t south = uint32_t(m.positions_mm.size() - 1);
  auto ring = [&](uint32_t r, uint32_t s) { return 1 + (r - 1) * segments + s % segments; };
  for (uint32_t s = 0; s < segments; ++s) m.triangles.push_back({0, ring(1, s), ring(1, s + 1)});
  for (uint32_t r = 1; r + 1 < rings; ++r)
    for (uint32_t s = 0; s < segments; ++s) {
      m.triangles.push_back({ring(r, s), ring(r + 1, s), ring(r + 1, s + 1)});
      m.triangles.push_back({ring(r, s), ring(r + 1, s + 1), ring(r, s + 1)});
    }
  for (uint32_t s = 0; s < segments; ++s) m.triangles.push_back({south, ring(rings - 1, s + 1), ring(rings - 1, s)});
  return m;
}

og::Mesh merged(const og::Mesh& a, const og::Mesh& b) {
  og::Mesh m = a;
  const auto offset = uint32_t(a.positions_mm.size());
  m.positions_mm.insert(m.positions_mm.end(), b.positions_mm.begin(), b.positions_mm.end());
  for (auto t : b.triangles) m.triangles.push_back({t[0] + offset, t[1] + offset, t[2] + offset});
  return m;
}

/// Standard deviation of the distance of the vertices from the origin.
double radial_spread(const og::Mesh& m) {
  double sum = 0.0, sum2 = 0.0;
  for (const auto& p : m.positions_mm) {
    const double r = p.cast<double>().norm();
    sum += r;
    sum2 += r * r;
  }
  const double n = double(m.positions_mm.size());
  return std::sqrt(std::max(0.0, sum2 / n - (sum / n) * (sum / n)));
}

// --------------------------------------------------------------------------------------------
// Generators

TEST(MeshGenerate, IcosphereHasTheClosedFormCountsAndEveryVertexOnTheSphere) {
  const Eigen::Vector3f c(12.0f, -7.0f, 30.0f);
  const float r = 50.0f;
  for (int n = 0; n <= 4; ++n) {
    SCOPED_TRACE(n);
    const og::Mesh m = og::make_icosphere(n, r, c);
    const size_t four_n = size_t(1) << (2 * n);
    EXPECT_EQ(m.vertex_count(), 10 * four_n + 2);
    EXPECT_EQ(m.triangle_count(), 20 * four_n);
    ASSERT_EQ(m.normals.size(), m.vertex_count());
    std::set<std::tuple<float, float, float>> distinct;
    for (size_t v = 0; v < m.vertex_count(); ++v) {
      const Eigen::Vector3d p = m.positions_mm[v].cast<double>();
      EXPECT_NEAR((p - c.cast<double>()).norm(), double(r), 1e-5) << v;  // a few float ulps at 80 mm
      EXPECT_NEAR(m.normals[v].norm(), 1.0f, 1e-6f) << v;
      EXPECT_NEAR((m.normals[v] - (m.positions_mm[v] - c) / r).norm(), 0.0f, 1e-6f) << v;
      distinct.emplace(m.positions_mm[v].x(), m.positions_mm[v].y(), m.positions_mm[v].z());
    }
    EXPECT_EQ(distinct.size(), m.vertex_count()) << "vertices are welded";
    const og::MeshTopology t = og::mesh_topology(m);
    EXPECT_TRUE(t.watertight());
    EXPECT_EQ(t.components, 1u);
    for (const auto& f : m.triangles) {  // counter-clockwise seen from outside
      const Eigen::Vector3f a = m.positions_mm[f[0]], b = m.positions_mm[f[1]], d = m.positions_mm[f[2]];
      EXPECT_GT((b - a).cross(d - a).dot((a + b + d) / 3.0f - c), 0.0f);
    }
  }
}

TEST(MeshGenerate, IcosphereWithoutSubdivisionIsTheRegularIcosahedron) {
  const float r = 10.0f;
  const og::Mesh m = og::make_icosphere(0, r);
  // Circumradius R of the regular icosahedron of edge a: R = a / 4 * sqrt(10 + 2 sqrt(5)).
  const double a = 4.0 * r / std::sqrt(10.0 + 2.0 * std::sqrt(5.0));
  for (const auto& f : m.triangles)
    for (int e = 0; e < 3; ++e)
      EXPECT_NEAR((m.positions_mm[f[size_t(e)]] - m.positions_mm[f[size_t((e + 1) % 3)]]).cast<double>().norm(), a, 1e-5);
  // Unit sphere about the origin: the normals are the positions.
  const og::Mesh unit = og::make_icosphere(2, 1.0f);
  EXPECT_EQ(unit.normals, unit.positions_mm);
}

TEST(MeshGenerate, IcosphereRejectsBadArguments) {
  EXPECT_THROW(og::make_icosphere(-1, 1.0f), og::ArgumentError);
  EXPECT_THROW(og::make_icosphere(11, 1.0f), og::ArgumentError);
  EXPECT_THROW(og::make_icosphere(1, 0.0f), og::ArgumentError);
  EXPECT_THROW(og::make_icosphere(1, -2.0f), og::ArgumentError);
  EXPECT_THROW(og::make_icosphere(1, std::numeric_limits<float>::quiet_NaN()), og::ArgumentError);
  EXPECT_THROW(og::make_icosphere(1, 1.0f, Eigen::Vector3f(0, std::numeric_limits<float>::infinity(), 0)),
               og::ArgumentError);
}

TEST(MeshGenerate, BoxHasItsCornersAndExactAreaAndVolume) {
  const Eigen::Vector3f lo(-1.0f, 2.0f, 3.0f), hi(3.0f, 5.0f, 8.0f);  // 4 x 3 x 5
  const og::Mesh b = og::make_box(lo, hi);
  ASSERT_EQ(b.vertex_count(), 8u);
  ASSERT_EQ(b.triangle_count(), 12u);
  EXPECT_TRUE(b.normals.empty());
  for (int i = 0; i < 8; ++i)
    EXPECT_EQ(b.positions_mm[size_t(i)],
              Eigen::Vector3f((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z()))
        << i;
  EXPECT_EQ(og::mesh_area_mm2(b), 2.0 * (4 * 3 + 4 * 5 + 3 * 5));
  EXPECT_EQ(og::mesh_signed_volume_mm3(b), 4.0 * 3.0 * 5.0);
  EXPECT_TRUE(og::mesh_topology(b).watertight());
  const Eigen::Vector3f mid = (lo + hi) / 2.0f;
  for (const auto& f : b.triangles) {  // on a face, counter-clockwise seen from outside
    const Eigen::Vector3f p = b.positions_mm[f[0]], q = b.positions_mm[f[1]], s = b.positions_mm[f[2]];
    EXPECT_EQ(((p.array() == q.array()) && (q.array() == s.array())).count(), 1);
    EXPECT_GT((q - p).cross(s - p).dot((p + q + s) / 3.0f - mid), 0.0f);
  }
}

TEST(MeshGenerate, BoxRejectsEmptyInvertedAndNonFiniteCorners) {
  const Eigen::Vector3f lo = Eigen::Vector3f::Zero();
  EXPECT_THROW(og::make_box(lo, Eigen::Vector3f(1, 0, 1)), og::ArgumentError);
  EXPECT_THROW(og::make_box(lo, Eigen::Vector3f(1, 1, -1)), og::ArgumentError);
  EXPECT_THROW(og::make_box(lo, Eigen::Vector3f(std::numeric_limits<float>::quiet_NaN(), 1, 1)), og::ArgumentError);
  EXPECT_THROW(og::make_box(Eigen::Vector3f::Constant(-std::numeric_limits<float>::infinity()), Eigen::Vector3f::Ones()),
               og::ArgumentError);
}

// --------------------------------------------------------------------------------------------
// Area and volume

TEST(MeshMeasure, UnitCubeHasArea6AndVolume1) {
  const og::Mesh cube = unit_cube();
  EXPECT_NEAR(og::mesh_area_mm2(cube), 6.0, 1e-12);
  EXPECT_NEAR(og::mesh_signed_volume_mm3(cube), 1.0, 1e-12);
}

TEST(MeshMeasure, BoxFarFromTheOriginKeepsItsExactVolume) {
  const og::Mesh b = og::make_box(Eigen::Vector3f(-3000.0f, 2000.0f, 1500.0f), Eigen::Vector3f(-2998.0f, 2003.0f, 1505.0f));
  EXPECT_NEAR(og::mesh_area_mm2(b), 2.0 * (6 + 10 + 15), 1e-6);
  EXPECT_NEAR(og::mesh_signed_volume_mm3(b), 30.0, 1e-6);
}

TEST(MeshMeasure, InvertedCubeHasNegativeVolume) {
  og::Mesh cube = unit_cube();
  for (auto& t : cube.triangles) std::swap(t[1], t[2]);
  EXPECT_NEAR(og::mesh_signed_volume_mm3(cube), -1.0, 1e-12);
}

TEST(MeshMeasure, OctahedronMatchesClosedForm) {
  const float r = 2.5f;
  const og::Mesh m = octahedron(r);
  // Eight equilateral faces of edge r*sqrt(2); volume 4/3 r^3.
  EXPECT_NEAR(og::mesh_area_mm2(m), 4.0 * std::sqrt(3.0) * r * r, 1e-9);
  EXPECT_NEAR(og::mesh_signed_volume_mm3(m), 4.0 / 3.0 * r * r * r, 1e-9);
}

TEST(MeshMeasure, IcosahedronMatchesClosedForm) {
  const og::Mesh m = og::make_icosphere(0, 10.0f);
  const double a = (m.positions_mm[0] - m.positions_mm[11]).cast<double>().norm();  // edge length
  EXPECT_NEAR(og::mesh_area_mm2(m), 5.0 * std::sqrt(3.0) * a * a, 1e-4);
  EXPECT_NEAR(og::mesh_signed_volume_mm3(m), 5.0 * (3.0 + std::sqrt(5.0)) / 12.0 * a * a * a, 1e-3);
}

TEST(MeshMeasure, FineSpheresApproachTheSphereFormulas) {
  const double r = 30.0;
  for (const og::Mesh& m : {og::make_icosphere(5, float(r)), uv_sphere(200, 400, float(r))}) {
    EXPECT_NEAR(og::mesh_area_mm2(m) / (4.0 * std::numbers::pi * r * r), 1.0, 2e-3);
    EXPECT_NEAR(og::mesh_signed_volume_mm3(m) / (4.0 / 3.0 * std::numbers::pi * r * r * r), 1.0, 3e-3);
  }
}

TEST(MeshMeasure, EmptyMeshMeasuresZero) {
  EXPECT_EQ(og::mesh_area_mm2(og::Mesh{}), 0.0);
  EXPECT_EQ(og::mesh_signed_volume_mm3(og::Mesh{}), 0.0);
}

// --------------------------------------------------------------------------------------------
// Topology

TEST(MeshTopology, ClosedCubeIsWatertightWithOneComponent) {
  const og::MeshTopology t = og::mesh_topology(unit_cube());
  EXPECT_EQ(t.boundary_edges, 0u);
  EXPECT_EQ(t.non_manifold_edges, 0u);
  EXPECT_EQ(t.inconsistent_edges, 0u);
  EXPECT_EQ(t.components, 1u);
  EXPECT_TRUE(t.watertight());
}

TEST(MeshTopology, CubeWithOneTriangleRemovedHasThreeBoundaryEdges) {
  og::Mesh cube = unit_cube();
  cube.triangles.erase(cube.triangles.begin() + 5);
  const og::MeshTopology t = og::mesh_topology(cube);
  EXPECT_EQ(t.boundary_edges, 3u);
  EXPECT_EQ(t.non_manifold_edges, 0u);
  EXPECT_EQ(t.inconsistent_edges, 0u);
  EXPECT_EQ(t.components, 1u);
  EXPECT_FALSE(t.watertight());
}

TEST(MeshTopology, FlippedTriangleMakesItsThreeEdgesInconsistent) {
  og::Mesh cube = unit_cube();
  std::swap(cube.triangles[7][0], cube.triangles[7][1]);
  const og::MeshTopology t = og::mesh_topology(cube);
  EXPECT_EQ(t.inconsistent_edges, 3u);
  EXPECT_EQ(t.boundary_edges, 0u);
  EXPECT_FALSE(t.watertight());
}

TEST(MeshTopology, ThreeTrianglesOnOneEdgeAreNonManifold) {
  og::Mesh m;
  m.positions_mm = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}};
  m.triangles = {{0, 1, 2}, {1, 0, 3}, {0, 1, 4}};
  const og::MeshTopology t = og::mesh_topology(m);
  EXPECT_EQ(t.non_manifold_edges, 1u);
  EXPECT_EQ(t.boundary_edges, 6u);
  EXPECT_EQ(t.components, 1u);
}

TEST(MeshTopology, TwoDisjointCubesAreTwoComponentsAndUnusedVerticesCountForNothing) {
  og::Mesh two = merged(unit_cube(), og::make_box(Eigen::Vector3f(5, 0, 0), Eigen::Vector3f(6, 1, 1)));
  two.positions_mm.emplace_back(100.0f, 100.0f, 100.0f);  // referenced by no triangle
  const og::MeshTopology t = og::mesh_topology(two);
  EXPECT_EQ(t.components, 2u);
  EXPECT_TRUE(t.watertight());
  EXPECT_NEAR(og::mesh_signed_volume_mm3(two), 2.0, 1e-12);
}

TEST(MeshTopology, SevenHundredThousandTrianglesTakeWellUnderASecond) {
  const og::Mesh m = uv_sphere(601, 600, 50.0f);  // 720,000 triangles
  ASSERT_EQ(m.triangle_count(), 720000u);
  const auto t0 = std::chrono::steady_clock::now();
  const og::MeshTopology t = og::mesh_topology(m);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_TRUE(t.watertight());
  EXPECT_EQ(t.components, 1u);
  EXPECT_LT(seconds, 1.0);
  RecordProperty("topology_seconds", std::to_string(seconds));
}

TEST(MeshTopology, EmptyMeshHasNoComponents) {
  const og::MeshTopology t = og::mesh_topology(og::Mesh{});
  EXPECT_EQ(t.components, 0u);
  EXPECT_TRUE(t.watertight());
}

TEST(MeshOps, OutOfRangeTriangleIndexThrowsArgumentError) {
  og::Mesh cube = unit_cube();
  cube.triangles[0][2] = 8;
  EXPECT_THROW(og::mesh_topology(cube), og::ArgumentError);
  EXPECT_THROW(og::mesh_area_mm2(cube), og::ArgumentError);
  EXPECT_THROW(og::mesh_signed_volume_mm3(cube), og::ArgumentError);
  EXPECT_THROW(og::largest_component(cube), og::ArgumentError);
  EXPECT_THROW(og::smooth_taubin(cube, 1), og::ArgumentError);
  EXPECT_THROW(og::simplify(cube, 0.5f), og::ArgumentError);
  EXPECT_THROW(og::compute_vertex_normals(cube), og::ArgumentError);
}

// --------------------------------------------------------------------------------------------
// Largest component

TEST(MeshLargestComponent, KeepsTheComponentWithMostTrianglesAndDropsItsUnusedVertices) {
  const og::Mesh sphere = og::make_icosphere(2, 3.0f);  // 320 triangles
  og::Mesh both = merged(og::make_box(Eigen::Vector3f(10, 0, 0), Eigen::Vector3f(11, 1, 1)), sphere);
  og::compute_vertex_normals(both);
  const og::Mesh kept = og::largest_component(both);
  EXPECT_EQ(kept.triangle_count(), sphere.triangle_count());
  EXPECT_EQ(kept.vertex_count(), sphere.vertex_count());
  EXPECT_EQ(kept.positions_mm, sphere.positions_mm);  // order kept
  EXPECT_EQ(kept.triangles, sphere.triangles);
  ASSERT_EQ(kept.normals.size(), kept.vertex_count());
  EXPECT_EQ(kept.normals[0], both.normals[8]);
  const og::MeshTopology t = og::mesh_topology(kept);
  EXPECT_EQ(t.components, 1u);
  EXPECT_TRUE(t.watertight());
}

TEST(MeshLargestComponent, OfASingleComponentIsTheMeshItselfAndOfNothingIsNothing) {
  const og::Mesh cube = unit_cube();
  const og::Mesh kept = og::largest_component(cube);
  EXPECT_EQ(kept.positions_mm, cube.positions_mm);
  EXPECT_EQ(kept.triangles, cube.triangles);
  EXPECT_TRUE(og::largest_component(og::Mesh{}).empty());
}

// --------------------------------------------------------------------------------------------
// Taubin smoothing

TEST(MeshTaubinSmoothing, ReducesNoiseOfASphereWhileKeepingItsVolume) {
  const float r = 50.0f;
  og::Mesh noisy = og::make_icosphere(5, r);  // 10,242 vertices
  std::mt19937 rng(12345);
  std::uniform_real_distribution<float> noise(-1.0f, 1.0f);
  for (auto& p : noisy.positions_mm) p *= 1.0f + noise(rng) / r;  // radial noise of +-1 mm
  const double volume_before = og::mesh_signed_volume_mm3(noisy);
  const double spread_before = radial_spread(noisy);
  ASSERT_GT(spread_before, 0.4);

  const og::Mesh smooth = og::smooth_taubin(noisy, 10);
  EXPECT_EQ(smooth.triangles, noisy.triangles);
  const double volume_after = og::mesh_signed_volume_mm3(smooth);
  EXPECT_NEAR(volume_after / volume_before, 1.0, 0.03);
  EXPECT_NEAR(volume_after / (4.0 / 3.0 * std::numbers::pi * r * r * r), 1.0, 0.03);
  EXPECT_LT(radial_spread(smooth), spread_before / 2.0);  // about 2.6x less for this mesh
  ASSERT_EQ(smooth.normals.size(), smooth.vertex_count());
  for (size_t v = 0; v < smooth.vertex_count(); v += 97)
    EXPECT_GT(smooth.normals[v].dot(smooth.positions_mm[v].normalized()), 0.9f);
}

TEST(MeshTaubinSmoothing, PlainLaplacianShrinksWhereTaubinDoesNot) {
  const og::Mesh sphere = og::make_icosphere(4, 20.0f);
  const double v0 = og::mesh_signed_volume_mm3(sphere);
  const double laplace = og::mesh_signed_volume_mm3(og::smooth_taubin(sphere, 20, 0.5f, 0.5f));
  const double taubin = og::mesh_signed_volume_mm3(og::smooth_taubin(sphere, 20));
  EXPECT_LT(laplace / v0, 0.97);
  EXPECT_NEAR(taubin / v0, 1.0, 0.01);
}

TEST(MeshTaubinSmoothing, ZeroIterationsOnlyRecomputesNormalsAndNegativeIterationsThrow) {
  const og::Mesh cube = unit_cube();
  const og::Mesh same = og::smooth_taubin(cube, 0);
  EXPECT_EQ(same.positions_mm, cube.positions_mm);
  EXPECT_EQ(same.normals.size(), cube.vertex_count());
  EXPECT_THROW(og::smooth_taubin(cube, -1), og::ArgumentError);
  EXPECT_THROW(og::smooth_taubin(cube, 1, std::numeric_limits<float>::quiet_NaN()), og::ArgumentError);
}

// --------------------------------------------------------------------------------------------
// Simplification

TEST(MeshSimplify, HalvesAFineSphereWithinTenPercentAndKeepsItWatertight) {
  const og::Mesh sphere = og::make_icosphere(5, 40.0f);  // 20,480 triangles
  const og::Mesh half = og::simplify(sphere, 0.5f);
  const double expected = 0.5 * double(sphere.triangle_count());
  EXPECT_NEAR(double(half.triangle_count()), expected, 0.1 * expected);
  EXPECT_LT(half.vertex_count(), sphere.vertex_count());
  const og::MeshTopology t = og::mesh_topology(half);
  EXPECT_TRUE(t.watertight()) << t.boundary_edges << " boundary, " << t.non_manifold_edges << " non-manifold, "
                              << t.inconsistent_edges << " inconsistent";
  EXPECT_EQ(t.components, 1u);
  EXPECT_NEAR(og::mesh_signed_volume_mm3(half) / og::mesh_signed_volume_mm3(sphere), 1.0, 0.01);
  ASSERT_EQ(half.normals.size(), half.vertex_count());
  // Every vertex is used by some triangle.
  std::vector<char> used(half.vertex_count(), 0);
  for (const auto& tri : half.triangles)
    for (uint32_t i : tri) used[i] = 1;
  EXPECT_EQ(std::count(used.begin(), used.end(), 0), 0);
}

TEST(MeshSimplify, RatioOneKeepsEveryTriangle) {
  const og::Mesh sphere = og::make_icosphere(3, 10.0f);
  const og::Mesh same = og::simplify(sphere, 1.0f);
  EXPECT_EQ(same.triangles, sphere.triangles);
  EXPECT_EQ(same.normals.size(), sphere.vertex_count());
}

TEST(MeshSimplify, RatioOutsideZeroToOneThrowsArgumentError) {
  const og::Mesh cube = unit_cube();
  for (float ratio : {0.0f, -0.25f, 1.5f, std::numeric_limits<float>::quiet_NaN(),
                      std::numeric_limits<float>::infinity()})
    EXPECT_THROW(og::simplify(cube, ratio), og::ArgumentError) << ratio;
}

// --------------------------------------------------------------------------------------------
// Normals

TEST(MeshVertexNormals, PointOutwardAndAreUnitLength) {
  og::Mesh m = octahedron(1.0f);
  og::compute_vertex_normals(m);
  ASSERT_EQ(m.normals.size(), 6u);
  for (size_t v = 0; v < 6; ++v) EXPECT_NEAR((m.normals[v] - m.positions_mm[v]).norm(), 0.0f, 1e-6f) << v;

  og::Mesh sphere = uv_sphere(40, 80, 5.0f);
  og::compute_vertex_normals(sphere);
  for (size_t v = 0; v < sphere.vertex_count(); ++v) {
    EXPECT_NEAR(sphere.normals[v].norm(), 1.0f, 1e-5f);
    EXPECT_GT(sphere.normals[v].dot(sphere.positions_mm[v].normalized()), 0.99f) << v;
  }
}

TEST(MeshVertexNormals, AreAreaWeighted) {
  // Vertex 0 is shared by a big triangle in the z=0 plane and a small one in the x=0 plane.
  og::Mesh m;
  m.positions_mm = {{0, 0, 0}, {3, 0, 0}, {0, 3, 0}, {0, 0, -1}, {0, 1, 0}};
  m.triangles = {{0, 1, 2}, {0, 3, 4}};
  og::compute_vertex_normals(m);
  // Areas 4.5 (normal +z) and 0.5 (normal +x): the normal leans 9:1 towards +z.
  EXPECT_NEAR((m.normals[0] - Eigen::Vector3f(0.5f, 0.0f, 4.5f).normalized()).norm(), 0.0f, 1e-6f);
  m.positions_mm.emplace_back(9.0f, 9.0f, 9.0f);  // unused vertex: zero normal
  og::compute_vertex_normals(m);
  EXPECT_EQ(m.normals.back(), Eigen::Vector3f::Zero());
}

}  // namespace
