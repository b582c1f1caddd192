#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <limits>
#include <random>
#include <set>

#include "engine/error.h"
#include "engine/isosurface.h"
#include "engine/mesh_ops.h"
#include "engine/volume_io.h"
#include "test_support.h"

using og::test::make_volume;

namespace {

constexpr double kPi = 3.14159265358979323846;

// Fraction of vertices whose gradient normal agrees with the area-weighted normal of the
// triangles around it: an independent check that triangles face outward.
double winding_agrees_with_gradient(const og::Mesh& m) {
  std::vector<Eigen::Vector3d> acc(m.vertex_count(), Eigen::Vector3d::Zero());
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d a = m.positions_mm[t[0]].cast<double>(), b = m.positions_mm[t[1]].cast<double>(),
                          c = m.positions_mm[t[2]].cast<double>();
    const Eigen::Vector3d n = (b - a).cross(c - a);
    for (uint32_t v : t) acc[v] += n;
  }
  size_t agree = 0, counted = 0;
  for (size_t v = 0; v < acc.size(); ++v) {
    if (acc[v].norm() < 1e-9) continue;
    ++counted;
    if (acc[v].dot(m.normals[v].cast<double>()) > 0) ++agree;
  }
  return counted ? double(agree) / double(counted) : 0.0;
}

}  // namespace

TEST(IsoSurface, SphereAreaAndVolumeMatchClosedFormWithinOnePercent) {
  const double R = 20.0;
  const Eigen::Vector3d c(25.3, 24.8, 25.1);
  auto vol = make_volume({52, 52, 52}, {1, 1, 1}, [&](const Eigen::Vector3d& p) { return 100.0 * (R - (p - c).norm()); });
  og::IsoSurfaceOptions opt;
  opt.iso = 0;
  const og::Mesh m = og::extract_isosurface(vol, opt);
  const auto topo = og::mesh_topology(m);
  EXPECT_TRUE(topo.watertight());
  EXPECT_EQ(topo.components, 1u);
  EXPECT_NEAR(og::mesh_area_mm2(m), 4 * kPi * R * R, 0.01 * 4 * kPi * R * R);
  EXPECT_NEAR(og::mesh_signed_volume_mm3(m), 4.0 / 3.0 * kPi * R * R * R, 0.01 * 4.0 / 3.0 * kPi * R * R * R);
  EXPECT_GT(winding_agrees_with_gradient(m), 0.999);
}

TEST(IsoSurface, TorusOnAnisotropicMirroredGridMatchesClosedForm) {
  // Anisotropic spacing and a direction matrix with determinant -1 (as InVesalius stores CTs):
  // the surface must still face outward and measure right in mm.
  const double Rt = 18.0, rt = 7.0;
  Eigen::Matrix3d dir;
  dir << 1, 0, 0, 0, -1, 0, 0, 0, 1;
  const Eigen::Vector3d origin(-30, 30, -15);
  auto vol = make_volume(
      {66, 66, 24}, {0.9, 0.9, 1.4},
      [&](const Eigen::Vector3d& p) {
        const double q = std::hypot(p.x(), p.y()) - Rt;
        return 100.0 * (rt - std::hypot(q, p.z()));
      },
      dir, origin);
  og::IsoSurfaceOptions opt;
  opt.iso = 0;
  const og::Mesh m = og::extract_isosurface(vol, opt);
  EXPECT_TRUE(og::mesh_topology(m).watertight());
  const double area = 4 * kPi * kPi * Rt * rt, volume = 2 * kPi * kPi * Rt * rt * rt;
  EXPECT_NEAR(og::mesh_area_mm2(m), area, 0.01 * area);
  EXPECT_NEAR(og::mesh_signed_volume_mm3(m), volume, 0.01 * volume);
  EXPECT_GT(winding_agrees_with_gradient(m), 0.999);
}

TEST(IsoSurface, RandomNoiseGivesWatertightSurfaceWithPaddedBorder) {
  // Noise exercises every case, ambiguous faces included: any inconsistency in the case table
  // shows up as boundary, non-manifold or badly oriented edges. The narrow range puts many voxels
  // exactly on the threshold (vertices on grid points).
  for (unsigned seed : {1u, 2u, 3u, 4u, 5u}) {
    for (int range : {100, 3}) {
      std::mt19937 rng(seed);
      std::uniform_int_distribution<int> d(-range, range);
      og::Volume v;
      v.dims = {23, 19, 17};
      v.voxels.resize(v.voxel_count());
      for (auto& x : v.voxels) x = int16_t(d(rng));
      og::IsoSurfaceOptions opt;
      opt.iso = range == 3 ? 0.0f : 0.5f;
      const og::Mesh m = og::extract_isosurface(v, opt);
      const auto topo = og::mesh_topology(m);
      EXPECT_GT(m.triangle_count(), 1000u);
      EXPECT_EQ(topo.boundary_edges, 0u) << "seed " << seed << " range " << range;
      EXPECT_EQ(topo.non_manifold_edges, 0u) << "seed " << seed << " range " << range;
      EXPECT_EQ(topo.inconsistent_edges, 0u) << "seed " << seed << " range " << range;
      EXPECT_GT(og::mesh_signed_volume_mm3(m), 0.0);
      // Every vertex has its own position, even where voxels sit exactly on the threshold.
      std::set<std::array<float, 3>> unique;
      for (const auto& p : m.positions_mm) unique.insert({p.x(), p.y(), p.z()});
      EXPECT_EQ(unique.size(), m.vertex_count()) << "seed " << seed << " range " << range;
    }
  }
}

TEST(IsoSurface, UnpaddedSurfaceIsOpenWhereItMeetsTheBorder) {
  auto vol = make_volume({20, 20, 20}, {1, 1, 1}, [](const Eigen::Vector3d& p) { return 10.0 * (8.0 - p.z()); });
  og::IsoSurfaceOptions opt;
  opt.iso = 0;
  opt.pad_border = false;
  const auto open = og::mesh_topology(og::extract_isosurface(vol, opt));
  EXPECT_GT(open.boundary_edges, 0u);
  opt.pad_border = true;
  const og::Mesh closed = og::extract_isosurface(vol, opt);
  EXPECT_TRUE(og::mesh_topology(closed).watertight());
  // Slab z in [-0.5, 8] over x, y in [-0.5, 19.5]: the cap lies half a voxel beyond the border
  // (less the 0.5 mm chamfers marching cubes cuts along the box's edges: about 0.4%).
  EXPECT_NEAR(og::mesh_signed_volume_mm3(closed), 20.0 * 20.0 * 8.5, 0.005 * 20.0 * 20.0 * 8.5);
}

TEST(IsoSurface, OutputIsIdenticalForAnyThreadCount) {
  const Eigen::Vector3d c(15, 14, 13);
  auto vol = make_volume({31, 29, 27}, {1, 1, 2}, [&](const Eigen::Vector3d& p) { return 100.0 * (11.0 - (p - c).norm()); });
  og::IsoSurfaceOptions opt;
  opt.iso = 0;
  opt.threads = 1;
  const og::Mesh a = og::extract_isosurface(vol, opt);
  for (int t : {2, 3, 5}) {
    opt.threads = t;
    const og::Mesh b = og::extract_isosurface(vol, opt);
    ASSERT_EQ(a.triangles, b.triangles);
    ASSERT_EQ(a.positions_mm, b.positions_mm);
  }
}

// The extractor that keeps its output and scratch gives, call after call, what a fresh extraction
// gives: across thresholds that grow and shrink the surface, volumes of other sizes, normals
// switched off and on, padding, and a surface that vanishes.
TEST(IsoSurface, AReusedExtractorGivesWhatAFreshExtractionGives) {
  const Eigen::Vector3d c(15, 14, 13);
  auto big = make_volume({31, 29, 27}, {1, 1, 2}, [&](const Eigen::Vector3d& p) { return 100.0 * (11.0 - (p - c).norm()); });
  auto small = make_volume({12, 9, 7}, {0.5, 0.7, 1.1}, [](const Eigen::Vector3d& p) { return 300.0 * std::sin(p.x()) * std::cos(p.y()) + 40 * p.z(); });
  og::IsoSurfaceExtractor extractor;
  og::Mesh kept;
  struct Step {
    const og::Volume* v;
    float iso;
    bool normals, pad;
  };
  const Step steps[] = {{&big, 0, true, true},      {&big, 500, true, true},  {&big, -300, true, false}, {&small, 0, false, true},
                        {&small, 80, true, false},  {&big, 5000, true, true}, {&big, 0, true, true}};
  size_t non_empty = 0;
  for (const Step& st : steps) {
    og::IsoSurfaceOptions opt;
    opt.iso = st.iso;
    opt.compute_normals = st.normals;
    opt.pad_border = st.pad;
    extractor.extract(*st.v, opt, kept);
    const og::Mesh fresh = og::extract_isosurface(*st.v, opt);
    ASSERT_EQ(kept.triangles, fresh.triangles) << "iso " << st.iso;
    ASSERT_EQ(kept.positions_mm, fresh.positions_mm) << "iso " << st.iso;
    ASSERT_EQ(kept.normals, fresh.normals) << "iso " << st.iso;
    EXPECT_EQ(kept.normals.empty(), !st.normals || kept.positions_mm.empty());
    non_empty += !fresh.empty();
  }
  EXPECT_EQ(non_empty, 6u) << "the iso of 5000 leaves no surface; every other step has one";
  og::IsoSurfaceOptions bad;
  bad.iso = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(extractor.extract(big, bad, kept), og::ArgumentError);
}

TEST(IsoSurface, VerticesLieOnTheIsoLevelOfTheirEdge) {
  // Plane f = x - 3.3 (mm): every vertex must sit at x = 3.3 exactly (linear interpolation).
  auto vol = make_volume({8, 6, 5}, {1, 1, 1}, [](const Eigen::Vector3d& p) { return 1000.0 * (p.x() - 3.3); });
  og::IsoSurfaceOptions opt;
  opt.iso = 0;
  opt.pad_border = false;
  const og::Mesh m = og::extract_isosurface(vol, opt);
  ASSERT_FALSE(m.empty());
  for (const auto& p : m.positions_mm) EXPECT_NEAR(p.x(), 3.3, 1e-5);
  for (const auto& n : m.normals) EXPECT_NEAR(n.x(), -1.0, 1e-5);  // outward = toward lower values
}

TEST(IsoSurface, RejectsNonFiniteThresholdAndEmptyVolume) {
  og::Volume v;
  v.dims = {4, 4, 4};
  v.voxels.assign(64, 0);
  og::IsoSurfaceOptions opt;
  opt.iso = std::nanf("");
  EXPECT_THROW(og::extract_isosurface(v, opt), og::ArgumentError);
  og::Volume empty;
  EXPECT_THROW(og::extract_isosurface(empty, {}), og::ArgumentError);
}

TEST(IsoSurface, CancelStopsTheExtraction) {
  auto vol = make_volume({40, 40, 40}, {1, 1, 1}, [](const Eigen::Vector3d& p) { return 100.0 * (15.0 - (p - Eigen::Vector3d(20, 20, 20)).norm()); });
  og::Progress progress;
  progress.cancel = true;
  og::IsoSurfaceOptions opt;
  opt.iso = 0;
  opt.progress = &progress;
  EXPECT_THROW(og::extract_isosurface(vol, opt), og::Cancelled);
}

TEST(IsoSurfaceOnSample, BoneAndSkinSurfacesAreWatertightAndFaceOutward) {
  OG_REQUIRE_SAMPLE(path);
  const og::Volume vol = og::read_inv3(path);
  for (float iso : {og::kIsoBoneHU, og::kIsoSkinHU}) {
    og::IsoSurfaceOptions opt;
    opt.iso = iso;
    const og::Mesh m = og::extract_isosurface(vol, opt);
    const auto topo = og::mesh_topology(m);
    EXPECT_TRUE(topo.watertight()) << "iso " << iso << ": boundary " << topo.boundary_edges << ", non-manifold "
                                   << topo.non_manifold_edges << ", inconsistent " << topo.inconsistent_edges;
    EXPECT_GT(og::mesh_signed_volume_mm3(m), 0.0) << "iso " << iso;
    EXPECT_GT(winding_agrees_with_gradient(m), 0.99) << "iso " << iso;
  }
}

TEST(IsoSurface, ThresholdsBeyondTheInt16RangeGiveTheWholeBoxOrNothing) {
  og::Volume v;
  v.dims = {5, 4, 3};
  v.voxels.assign(v.voxel_count(), int16_t(-32768));
  og::IsoSurfaceOptions opt;
  opt.iso = -40000.0f;  // every voxel inside: the padded surface is the volume's box
  const og::Mesh box = og::extract_isosurface(v, opt);
  EXPECT_TRUE(og::mesh_topology(box).watertight());
  EXPECT_GT(og::mesh_signed_volume_mm3(box), 0.9 * 5 * 4 * 3);
  opt.iso = 40000.0f;
  EXPECT_TRUE(og::extract_isosurface(v, opt).empty());
}
