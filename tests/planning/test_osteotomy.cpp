// Osteotomy on label volumes: cut geometry against closed forms on synthetic box volumes, the split
// into segments and fragments, per-segment watertight surfaces, label look-up, argument checks,
// and one bounded Le Fort I plane on the sample CT.
#include <gtest/gtest.h>

#include "../engine/test_support.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <set>
#include <string>
#include <vector>

#include "engine/error.h"
#include "engine/mesh_ops.h"
#include "engine/paths.h"
#include "engine/volume.h"
#include "engine/volume_io.h"
#include "planning/osteotomy.h"

using og::plan::CurveCut;
using og::plan::FragmentPolicy;
using og::plan::LabelVolume;
using og::plan::PlaneCut;
using og::plan::SplitReport;

namespace {

constexpr int16_t kBoneHU = 1000;
constexpr int16_t kAirHU = -1000;

// A synthetic CT: kBoneHU where bone(i, j, k), kAirHU elsewhere.
og::Volume make_ct(std::array<int, 3> dims, Eigen::Vector3d spacing, Eigen::Matrix3d direction, Eigen::Vector3d origin,
                   const std::function<bool(int, int, int)>& bone) {
  og::Volume v;
  v.dims = dims;
  v.spacing_mm = spacing;
  v.direction = direction;
  v.origin_mm = origin;
  v.voxels.resize(v.voxel_count());
  for (int k = 0; k < dims[2]; ++k)
    for (int j = 0; j < dims[1]; ++j)
      for (int i = 0; i < dims[0]; ++i) v.voxels[v.index(i, j, k)] = bone(i, j, k) ? kBoneHU : kAirHU;
  return v;
}

Eigen::Matrix3d mirrored() {
  Eigen::Matrix3d d;
  d << 1, 0, 0, 0, -1, 0, 0, 0, 1;  // rows anterior-going, as InVesalius stores them (det -1)
  return d;
}

// A box of bone occupying voxels [lo, hi] (inclusive) on an anisotropic, mirrored grid.
struct BoxCase {
  std::array<int, 3> lo{4, 5, 6}, hi{33, 30, 37};
  og::Volume ct = make_ct({40, 38, 44}, {0.8, 0.9, 1.1}, mirrored(), {-12.0, 30.0, 7.0}, [this](int i, int j, int k) {
    return i >= lo[0] && i <= hi[0] && j >= lo[1] && j <= hi[1] && k >= lo[2] && k <= hi[2];
  });
  size_t n(int a) const { return size_t(hi[a] - lo[a] + 1); }
  size_t voxels() const { return n(0) * n(1) * n(2); }
  // The box's faces lie half a voxel beyond its outer voxel centres: its exact extent along k.
  double z_min() const { return ct.position_mm(0, 0, lo[2] - 0.5).z(); }
  double z_max() const { return ct.position_mm(0, 0, hi[2] + 0.5).z(); }
  double cross_section_mm2() const { return double(n(0)) * ct.spacing_mm[0] * double(n(1)) * ct.spacing_mm[1]; }
  Eigen::Vector3d centre() const {
    return ct.position_mm(0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), 0.5 * (lo[2] + hi[2]));
  }
};

LabelVolume mask_of(const og::Volume& ct, double iso_spacing_mm = 0) {
  return og::plan::bone_mask(ct, 226.0f, 3071.0f, iso_spacing_mm);
}

// Voxels of the box whose centres satisfy `pred` (counted from the CT grid, independently of the
// code under test).
size_t count_box_voxels(const BoxCase& b, const std::function<bool(const Eigen::Vector3d&)>& pred) {
  size_t c = 0;
  for (int k = b.lo[2]; k <= b.hi[2]; ++k)
    for (int j = b.lo[1]; j <= b.hi[1]; ++j)
      for (int i = b.lo[0]; i <= b.hi[0]; ++i)
        if (pred(b.ct.position_mm(i, j, k))) ++c;
  return c;
}

size_t non_zero(const LabelVolume& lv) {
  return size_t(std::count_if(lv.labels.begin(), lv.labels.end(), [](uint16_t l) { return l != 0; }));
}

// Surface area and enclosed volume check: watertight, outward (positive volume) and within one voxel
// layer (area times the smallest spacing) of the voxel volume.
void expect_surface_matches(const LabelVolume& lv, const og::plan::Segment& seg) {
  const og::Mesh m = og::plan::segment_surface(lv, seg.label);
  const og::MeshTopology topo = og::mesh_topology(m);
  EXPECT_TRUE(topo.watertight()) << "label " << seg.label << ": boundary " << topo.boundary_edges << " non-manifold "
                                 << topo.non_manifold_edges << " inconsistent " << topo.inconsistent_edges;
  const double v = og::mesh_signed_volume_mm3(m);
  const double layer = og::mesh_area_mm2(m) * lv.spacing_mm.minCoeff();
  EXPECT_GT(v, 0) << "label " << seg.label << " faces inward";
  EXPECT_NEAR(v, seg.volume_mm3, layer) << "label " << seg.label;
  // The marching-cubes surface of a voxel set only loses its chamfered edges: far less than a layer.
  EXPECT_NEAR(v, seg.volume_mm3, 0.25 * layer) << "label " << seg.label;
}

using og::test::argument_error_of;

}  // namespace

// ---------------------------------------------------------------------------------------------
// bone_mask

TEST(OsteotomyMask, CtResolutionKeepsTheGridAndThresholdsInclusively) {
  og::Volume ct = make_ct({6, 5, 4}, {0.5, 0.6, 2.0}, mirrored(), {1, 2, 3}, [](int, int, int) { return false; });
  for (size_t v = 0; v < ct.voxels.size(); ++v) ct.voxels[v] = int16_t(int(v) * 10 - 100);
  const LabelVolume lv = og::plan::bone_mask(ct, 0.0f, 500.0f);
  EXPECT_EQ(lv.dims, ct.dims);
  EXPECT_EQ(lv.spacing_mm, ct.spacing_mm);
  EXPECT_EQ(lv.origin_mm, ct.origin_mm);
  EXPECT_EQ(lv.direction, ct.direction);
  ASSERT_EQ(lv.labels.size(), ct.voxels.size());
  for (size_t v = 0; v < ct.voxels.size(); ++v)
    EXPECT_EQ(lv.labels[v], (ct.voxels[v] >= 0 && ct.voxels[v] <= 500) ? 1 : 0) << v;
  EXPECT_EQ(lv.count(1), 51u);  // HU 0, 10, ..., 500
  // Geometry helpers agree with og::Volume's.
  EXPECT_TRUE(lv.position_mm(1.5, 2, 3).isApprox(ct.position_mm(1.5, 2, 3)));
  EXPECT_TRUE(lv.index_of(ct.position_mm(1.5, 2, 3)).isApprox(Eigen::Vector3d(1.5, 2, 3)));
}

TEST(OsteotomyMask, IsotropicResamplingCoversTheSameExtentAndInterpolatesHU) {
  // HU linear in x: trilinear interpolation is exact, so the threshold falls at a known x.
  og::Volume ct = make_ct({11, 7, 5}, {1.0, 1.0, 2.0}, mirrored(), {5, -3, 2}, [](int, int, int) { return false; });
  for (int k = 0; k < 5; ++k)
    for (int j = 0; j < 7; ++j)
      for (int i = 0; i < 11; ++i) ct.voxels[ct.index(i, j, k)] = int16_t(100 * i);  // HU = 100 x_mm
  const LabelVolume lv = og::plan::bone_mask(ct, 345.0f, 10000.0f, 0.5);
  EXPECT_EQ(lv.dims, (std::array<int, 3>{21, 13, 17}));  // (n - 1) * spacing / 0.5 + 1
  EXPECT_EQ(lv.spacing_mm, Eigen::Vector3d::Constant(0.5));
  EXPECT_EQ(lv.origin_mm, ct.origin_mm);
  EXPECT_EQ(lv.direction, ct.direction);
  // HU >= 345 <=> x >= 3.45 mm <=> i >= 7 (x = 3.5) on the 0.5 mm grid.
  for (int k = 0; k < lv.dims[2]; ++k)
    for (int j = 0; j < lv.dims[1]; ++j)
      for (int i = 0; i < lv.dims[0]; ++i) ASSERT_EQ(lv.at(i, j, k), i >= 7 ? 1 : 0) << i << " " << j << " " << k;
}

TEST(OsteotomyMask, ResampledBoxKeepsItsVolumeWithinOneLayer) {
  const BoxCase b;
  const LabelVolume lv = mask_of(b.ct, 0.4);
  const double box_mm3 = double(b.voxels()) * b.ct.spacing_mm.prod();
  const double vol = double(non_zero(lv)) * lv.voxel_volume_mm3();
  const double area = 2 * (double(b.n(0)) * 0.8 * double(b.n(1)) * 0.9 + double(b.n(0)) * 0.8 * double(b.n(2)) * 1.1 +
                           double(b.n(1)) * 0.9 * double(b.n(2)) * 1.1);
  EXPECT_NEAR(vol, box_mm3, area * 0.4);  // one layer of the 0.4 mm grid
  LabelVolume copy = lv;
  EXPECT_EQ(og::plan::split(copy, 0, FragmentPolicy::Drop).segments.size(), 1u);
}

// ---------------------------------------------------------------------------------------------
// Plane cuts

TEST(OsteotomyCut, DiscLargerThanTheBoxSplitsItIntoTwoBoxesMinusTheKerfSlab) {
  const BoxCase b;
  LabelVolume lv = mask_of(b.ct);
  ASSERT_EQ(non_zero(lv), b.voxels());
  PlaneCut cut;
  // Across the middle, off the voxel layers so no centre lies exactly on the kerf's edge.
  cut.point_mm = b.centre() + Eigen::Vector3d(0.3, -0.2, 0.37);
  cut.normal = {0, 0, 2.0};  // normalised on use
  cut.radius_mm = 100;
  cut.kerf_mm = 1.0;
  og::plan::apply_cut(lv, cut);

  // The slab from the grid: the k layers whose centres lie within half the slab of the plane; the
  // slab is the kerf or, thicker, one voxel step along the normal (1.1 mm slices here).
  const double zc = cut.point_mm.z(), h = 0.5 * std::max(1.0, 1.1);
  int layers = 0;
  for (int k = b.lo[2]; k <= b.hi[2]; ++k)
    if (std::abs(b.ct.position_mm(0, 0, k).z() - zc) <= h) ++layers;
  ASSERT_EQ(layers, 1);  // 1.0 mm kerf, 1.1 mm slices
  const size_t slab = size_t(layers) * b.n(0) * b.n(1);
  EXPECT_EQ(non_zero(lv), b.voxels() - slab);

  const SplitReport rep = og::plan::split(lv, 0, FragmentPolicy::MergeIntoLargestNeighbour);
  ASSERT_EQ(rep.segments.size(), 2u);
  EXPECT_TRUE(rep.fragments.empty());
  EXPECT_EQ(rep.segments[0].voxels + rep.segments[1].voxels, b.voxels() - slab);
  EXPECT_GE(rep.segments[0].voxels, rep.segments[1].voxels);
  EXPECT_EQ(rep.segments[0].label, 1);
  EXPECT_EQ(rep.segments[1].label, 2);
  EXPECT_EQ(lv.count(1) + lv.count(2), b.voxels() - slab);
  // Each half analytically: cross-section x (distance from the box face to the kerf face), within
  // one voxel layer.
  const double A = b.cross_section_mm2(), layer = A * b.ct.spacing_mm[2];
  const double below = A * (zc - h - b.z_min()), above = A * (b.z_max() - (zc + h));
  const auto& lower = rep.segments[0].centroid_mm.z() < zc ? rep.segments[0] : rep.segments[1];
  const auto& upper = rep.segments[0].centroid_mm.z() < zc ? rep.segments[1] : rep.segments[0];
  EXPECT_NEAR(lower.volume_mm3, below, layer);
  EXPECT_NEAR(upper.volume_mm3, above, layer);
  EXPECT_LT(lower.centroid_mm.z(), zc);
  EXPECT_GT(upper.centroid_mm.z(), zc);
  for (const auto& s : rep.segments) expect_surface_matches(lv, s);
}

TEST(OsteotomyCut, ObliquePlaneRemovesExactlyTheVoxelsWithinHalfTheKerf) {
  const BoxCase b;
  LabelVolume lv = mask_of(b.ct);
  PlaneCut cut;
  cut.point_mm = b.centre() + Eigen::Vector3d(0.13, 0.07, -0.21);
  cut.normal = Eigen::Vector3d(0.2, -0.1, 1.0);
  cut.radius_mm = 60;
  cut.kerf_mm = 1.5;
  og::plan::apply_cut(lv, cut);
  const Eigen::Vector3d n = cut.normal.normalized();
  const size_t slab = count_box_voxels(b, [&](const Eigen::Vector3d& c) { return std::abs(n.dot(c - cut.point_mm)) <= 0.75; });
  EXPECT_EQ(non_zero(lv), b.voxels() - slab);
  const SplitReport rep = og::plan::split(lv, 0, FragmentPolicy::Drop);
  ASSERT_EQ(rep.segments.size(), 2u);
  // The plane crosses only the box's top and bottom faces: the part below has the cross-section
  // times the plane's mean height above the bottom face (its height at the centre), less half the
  // slab (thickness kerf / n_z along z).
  const double A = b.cross_section_mm2(), zc = cut.point_mm.z() +
                                                 (-(n.x() * (b.centre().x() - cut.point_mm.x()) + n.y() * (b.centre().y() - cut.point_mm.y())) / n.z());
  const double half_slab_z = 0.75 / n.z();
  const double below = A * (zc - half_slab_z - b.z_min()), above = A * (b.z_max() - (zc + half_slab_z));
  const double layer = A * b.ct.spacing_mm[2];
  const auto& lower = rep.segments[0].centroid_mm.z() < zc ? rep.segments[0] : rep.segments[1];
  const auto& upper = rep.segments[0].centroid_mm.z() < zc ? rep.segments[1] : rep.segments[0];
  EXPECT_NEAR(lower.volume_mm3, below, layer);
  EXPECT_NEAR(upper.volume_mm3, above, layer);
}

// Bone that a plane of slab half-width h leaves on both of its sides in face-neighbouring voxels
// (a bridge across the cut that a 6-connected split keeps): counted on the CT grid, by brute force.
size_t bridges(const og::Volume& ct, const LabelVolume& lv, const Eigen::Vector3d& p, const Eigen::Vector3d& n, double h) {
  size_t count = 0;
  auto side = [&](int i, int j, int k) {
    const double d = n.dot(ct.position_mm(i, j, k) - p);
    return d > h ? 1 : d < -h ? -1 : 0;
  };
  for (int k = 0; k < ct.dims[2]; ++k)
    for (int j = 0; j < ct.dims[1]; ++j)
      for (int i = 0; i < ct.dims[0]; ++i) {
        if (lv.labels[ct.index(i, j, k)] == 0) continue;
        const int s0 = side(i, j, k);
        for (const auto& [di, dj, dk] : {std::array{1, 0, 0}, std::array{0, 1, 0}, std::array{0, 0, 1}}) {
          const int a = i + di, b = j + dj, c = k + dk;
          if (a >= ct.dims[0] || b >= ct.dims[1] || c >= ct.dims[2] || lv.labels[ct.index(a, b, c)] == 0) continue;
          if (s0 != 0 && side(a, b, c) == -s0) ++count;
        }
      }
  return count;
}

TEST(OsteotomyCut, ABladeThinnerThanTheSlicesStillCutsThrough) {
  // A 1 mm blade on 1.5 mm slices, tilted 5 deg like the sample's occlusal plane: a slab of 1 mm
  // would let face-neighbouring voxels 1.49 mm apart along the normal lie on both of its sides.
  const og::Volume ct = make_ct({36, 36, 30}, {0.957, 0.957, 1.5}, mirrored(), {0, 0, 0},
                                [](int i, int j, int k) { return i >= 2 && i <= 33 && j >= 2 && j <= 33 && k >= 3 && k <= 26; });
  const Eigen::Vector3d n = Eigen::Vector3d(-0.00138, -0.08515, 0.99637).normalized();
  const Eigen::Vector3d p = ct.position_mm(17.3, 16.8, 14.6);
  const LabelVolume whole = mask_of(ct);
  ASSERT_GT(bridges(ct, whole, p, n, 0.5), 0u) << "a 1 mm slab would leave bridges here (what the test guards against)";

  LabelVolume lv = whole;
  PlaneCut cut;
  cut.point_mm = p;
  cut.normal = n;
  cut.radius_mm = 80;
  cut.kerf_mm = 1.0;
  // The grid kerf: the largest step along the normal between face neighbours, |n_z| * 1.5 mm here.
  const double expected = std::max({1.0, std::abs(n.x()) * 0.957, std::abs(n.y()) * 0.957, std::abs(n.z()) * 1.5});
  EXPECT_NEAR(og::plan::grid_kerf_mm(lv, n, 1.0), expected, 1e-12);
  EXPECT_NEAR(og::plan::grid_kerf_mm(lv, n, 2.0), 2.0, 1e-12) << "a blade thicker than the step is itself";
  og::plan::apply_cut(lv, cut);
  EXPECT_EQ(bridges(ct, lv, p, n, 0), 0u);
  // Removed: exactly the bone voxels within half the grid kerf (counted here from the CT grid).
  size_t slab = 0;
  for (int k = 0; k < ct.dims[2]; ++k)
    for (int j = 0; j < ct.dims[1]; ++j)
      for (int i = 0; i < ct.dims[0]; ++i)
        if (whole.labels[ct.index(i, j, k)] != 0 && std::abs(n.dot(ct.position_mm(i, j, k) - p)) <= 0.5 * expected) ++slab;
  EXPECT_EQ(non_zero(lv), non_zero(whole) - slab);
  EXPECT_EQ(og::plan::split(lv, 0, FragmentPolicy::Drop).segments.size(), 2u);

  // A cutting curve the same way: a line across the box swept right through it, 1 mm blade.
  LabelVolume lc = whole;
  CurveCut curve;
  const Eigen::Vector3d along = n.cross(Eigen::Vector3d(1, 0, 0)).normalized(), across = n.cross(along).normalized();
  curve.points_mm = {p - 40 * across - 30 * along, p + 40 * across - 30 * along};
  curve.direction = along;
  curve.depth_mm = 60;
  curve.kerf_mm = 1.0;
  og::plan::apply_cut(lc, curve);
  EXPECT_EQ(bridges(ct, lc, p, n, 0), 0u);
  EXPECT_EQ(og::plan::split(lc, 0, FragmentPolicy::Drop).segments.size(), 2u);
}

TEST(OsteotomyCut, DiscSmallerThanTheBoxDoesNotSplitIt) {
  const BoxCase b;
  LabelVolume lv = mask_of(b.ct);
  PlaneCut cut;
  cut.point_mm = b.centre() + Eigen::Vector3d(0.1, 0.2, 0.37);
  cut.normal = {0, 0, 1};
  cut.radius_mm = 7.0;  // the box is 24 x 23.4 mm across
  og::plan::apply_cut(lv, cut);
  const size_t removed = count_box_voxels(b, [&](const Eigen::Vector3d& c) {
    const Eigen::Vector3d d = c - cut.point_mm;
    return std::abs(d.z()) <= 0.5 && d.head<2>().norm() <= 7.0;
  });
  EXPECT_GT(removed, 100u);
  EXPECT_EQ(non_zero(lv), b.voxels() - removed);
  const SplitReport rep = og::plan::split(lv, 0, FragmentPolicy::MergeIntoLargestNeighbour);
  ASSERT_EQ(rep.segments.size(), 1u);
  EXPECT_EQ(rep.segments[0].voxels, b.voxels() - removed);
}

TEST(OsteotomyCut, PolygonBoundWorksLikeTheDisc) {
  const BoxCase b;
  PlaneCut disc;
  disc.point_mm = b.centre() + Eigen::Vector3d(0.3, -0.2, 0.37);
  disc.normal = {0, 0, 1};
  disc.radius_mm = 100;
  LabelVolume by_disc = mask_of(b.ct);
  og::plan::apply_cut(by_disc, disc);

  // A square polygon larger than the box, its points off the plane (they are projected onto it).
  PlaneCut poly = disc;
  poly.radius_mm = 0;
  const Eigen::Vector3d c = disc.point_mm;
  poly.polygon_mm = {c + Eigen::Vector3d(-30, -30, 5), c + Eigen::Vector3d(30, -30, -2), c + Eigen::Vector3d(30, 30, 9),
                     c + Eigen::Vector3d(-30, 30, -40)};
  LabelVolume by_poly = mask_of(b.ct);
  og::plan::apply_cut(by_poly, poly);
  EXPECT_EQ(by_poly.labels, by_disc.labels);
  EXPECT_EQ(og::plan::split(by_poly, 0, FragmentPolicy::Drop).segments.size(), 2u);

  // A small polygon inside the box (an L shape: not convex) cuts a slot without splitting.
  PlaneCut small = poly;
  small.polygon_mm = {c + Eigen::Vector3d(-6, -6, 0), c + Eigen::Vector3d(6, -6, 0), c + Eigen::Vector3d(6, 0, 0),
                      c + Eigen::Vector3d(0, 0, 0),   c + Eigen::Vector3d(0, 6, 0),  c + Eigen::Vector3d(-6, 6, 0)};
  LabelVolume slot = mask_of(b.ct);
  og::plan::apply_cut(slot, small);
  const size_t removed = count_box_voxels(b, [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d d = p - c;
    const bool in_l = d.x() > -6 && d.x() < 6 && d.y() > -6 && d.y() < 6 && !(d.x() > 0 && d.y() > 0);
    return std::abs(d.z()) <= 0.5 && in_l;
  });
  EXPECT_GT(removed, 50u);
  EXPECT_EQ(non_zero(slot), b.voxels() - removed);
  EXPECT_EQ(og::plan::split(slot, 0, FragmentPolicy::Drop).segments.size(), 1u);
}

// ---------------------------------------------------------------------------------------------
// Curve cuts

TEST(OsteotomyCut, ClosedCurveSweptThroughASlabCutsOutAPlug) {
  // A slab 38 x 38 x 10 voxels of 1 mm; a closed square loop of side 16 mm above it, swept down
  // through it: the plug inside the loop comes out.
  const og::Volume ct = make_ct({40, 40, 20}, {1, 1, 1}, Eigen::Matrix3d::Identity(), {0, 0, 0},
                                [](int i, int j, int k) { return i >= 1 && i <= 38 && j >= 1 && j <= 38 && k >= 5 && k <= 14; });
  LabelVolume lv = mask_of(ct);
  const double side = 16, thickness = 10, x0 = 12.25, y0 = 11.75;
  CurveCut cut;
  cut.points_mm = {{x0, y0, 16.3}, {x0 + side, y0, 16.3}, {x0 + side, y0 + side, 16.3}, {x0, y0 + side, 16.3}};
  cut.closed = true;
  cut.direction = {0, 0, -3};
  cut.depth_mm = 16;
  cut.kerf_mm = 1.0;
  og::plan::apply_cut(lv, cut);
  const SplitReport rep = og::plan::split(lv, 0, FragmentPolicy::Drop);
  ASSERT_EQ(rep.segments.size(), 2u);
  const auto& plug = rep.segments[1];
  EXPECT_NEAR(plug.volume_mm3, side * side * thickness, 4 * side * thickness * 1.0);  // one voxel layer
  // Exactly: the centres more than kerf/2 inside the loop, x in 13..27 and y in 13..27.
  EXPECT_EQ(plug.voxels, 15u * 15u * 10u);
  EXPECT_NEAR(plug.centroid_mm.x(), x0 + side / 2 - 0.25, 1e-9);
  EXPECT_NEAR(plug.centroid_mm.y(), y0 + side / 2 + 0.25, 1e-9);
  // The kerf wall: voxels within 0.5 mm of the square's sides, through the whole slab.
  size_t wall = 0;
  for (int j = 1; j <= 38; ++j)
    for (int i = 1; i <= 38; ++i) {
      const double x = i, y = j;
      const bool near_x = std::abs(x - x0) <= 0.5 || std::abs(x - x0 - side) <= 0.5;
      const bool near_y = std::abs(y - y0) <= 0.5 || std::abs(y - y0 - side) <= 0.5;
      const bool within_x = x >= x0 - 0.5 && x <= x0 + side + 0.5, within_y = y >= y0 - 0.5 && y <= y0 + side + 0.5;
      if ((near_x && within_y) || (near_y && within_x)) ++wall;
    }
  EXPECT_EQ(rep.segments[0].voxels + plug.voxels, 38u * 38u * 10u - wall * 10u);
  for (const auto& s : rep.segments) expect_surface_matches(lv, s);
}

TEST(OsteotomyCut, OpenCurveStopsAtItsDepth) {
  // An open straight curve across the slab, swept 4 mm down into its 10 mm: a groove, no split.
  const og::Volume ct = make_ct({30, 30, 20}, {1, 1, 1}, Eigen::Matrix3d::Identity(), {0, 0, 0},
                                [](int i, int j, int k) { return i >= 1 && i <= 28 && j >= 1 && j <= 28 && k >= 5 && k <= 14; });
  LabelVolume lv = mask_of(ct);
  CurveCut cut;
  cut.points_mm = {{-5, 10.2, 14.6}, {35, 10.2, 14.6}};
  cut.direction = {0, 0, -1};
  cut.depth_mm = 4;
  cut.kerf_mm = 1.0;
  og::plan::apply_cut(lv, cut);
  // Removed: row y = 10 (|10 - 10.2| <= 0.5) and layers z = 11..14 (the sweep ends at z = 10.6; the
  // centre at z = 10 lies sqrt(0.6^2 + 0.2^2) > 0.5 mm from that edge), across all 28 columns.
  EXPECT_EQ(non_zero(lv), 28u * 28u * 10u - 28u * 4u);
  EXPECT_EQ(og::plan::split(lv, 0, FragmentPolicy::Drop).segments.size(), 1u);
  // Deeper than the slab, it splits it.
  cut.depth_mm = 12;
  og::plan::apply_cut(lv, cut);
  EXPECT_EQ(og::plan::split(lv, 0, FragmentPolicy::Drop).segments.size(), 2u);
}

// ---------------------------------------------------------------------------------------------
// Split

TEST(OsteotomySplit, UsesSixConnectivity) {
  LabelVolume lv;
  lv.dims = {4, 4, 4};
  lv.labels.assign(64, 0);
  lv.labels[lv.index(0, 0, 0)] = 1;
  lv.labels[lv.index(1, 1, 0)] = 1;  // shares an edge with (0, 0, 0)
  lv.labels[lv.index(2, 2, 1)] = 1;  // shares a corner with (1, 1, 0)
  lv.labels[lv.index(3, 3, 3)] = 7;  // any non-zero label is bone
  lv.labels[lv.index(3, 3, 2)] = 9;  // joined to (3, 3, 3) through a face, whatever its label
  const SplitReport rep = og::plan::split(lv, 0, FragmentPolicy::Drop);
  ASSERT_EQ(rep.segments.size(), 4u);
  EXPECT_EQ(rep.segments[0].voxels, 2u);
  EXPECT_EQ(lv.at(3, 3, 3), 1);
  EXPECT_EQ(lv.at(3, 3, 2), 1);
  // Equal sizes: in memory order of their first voxel.
  EXPECT_EQ(lv.at(0, 0, 0), 2);
  EXPECT_EQ(lv.at(1, 1, 0), 3);
  EXPECT_EQ(lv.at(2, 2, 1), 4);
  EXPECT_NEAR(rep.segments[0].volume_mm3, 2.0, 1e-12);
  EXPECT_TRUE(rep.segments[0].centroid_mm.isApprox(Eigen::Vector3d(3, 3, 2.5)));
}

namespace {

// A box cut into a big bottom part, a medium middle and a thin top cap (two voxel layers) by two
// planes, plus an isolated speck far from everything.
struct ThreePieces {
  og::Volume ct = make_ct({30, 30, 40}, {1, 1, 1}, Eigen::Matrix3d::Identity(), {0, 0, 0}, [](int i, int j, int k) {
    return (i >= 2 && i <= 21 && j >= 2 && j <= 21 && k >= 2 && k <= 30) || (i == 27 && j == 27 && k == 37);
  });
  LabelVolume lv = mask_of(ct);
  ThreePieces() {
    PlaneCut cut;
    cut.normal = {0, 0, 1};
    cut.radius_mm = 40;
    cut.kerf_mm = 1.0;
    cut.point_mm = {12, 12, 18.2};  // clears k = 18: bottom k 2..17 (16 layers), middle from 19
    og::plan::apply_cut(lv, cut);
    cut.point_mm = {12, 12, 28.2};  // clears k = 28: middle k 19..27 (9 layers), cap k 29..30
    og::plan::apply_cut(lv, cut);
  }
};

}  // namespace

TEST(OsteotomySplit, FragmentsMergeIntoTheNeighbourTheyFaceMost) {
  ThreePieces t;
  const SplitReport rep = og::plan::split(t.lv, 900.0, FragmentPolicy::MergeIntoLargestNeighbour);
  EXPECT_EQ(rep.policy, FragmentPolicy::MergeIntoLargestNeighbour);
  ASSERT_EQ(rep.segments.size(), 2u);
  ASSERT_EQ(rep.fragments.size(), 2u);
  // The cap (800 mm^3) faces the middle across the kerf, not the (larger) bottom.
  EXPECT_EQ(rep.fragments[0].voxels, 800u);
  EXPECT_EQ(rep.fragments[0].label, 2);
  EXPECT_EQ(rep.fragments[1].voxels, 1u);  // the speck reaches nothing within 2 mm: dropped
  EXPECT_EQ(rep.fragments[1].label, 0);
  EXPECT_EQ(rep.segments[0].voxels, 400u * 16u);
  EXPECT_EQ(rep.segments[1].voxels, 400u * 9u + 800u);
  EXPECT_NEAR(rep.segments[1].volume_mm3, 4400.0, 1e-9);
  EXPECT_EQ(t.lv.at(10, 10, 29), 2);
  EXPECT_EQ(t.lv.at(10, 10, 20), 2);
  EXPECT_EQ(t.lv.at(10, 10, 10), 1);
  EXPECT_EQ(t.lv.at(27, 27, 37), 0);
  EXPECT_EQ(t.lv.count(2), 4400u);
  // The merged segment (two pieces apart across the kerf) still gives a closed surface.
  expect_surface_matches(t.lv, rep.segments[1]);
}

TEST(OsteotomySplit, FragmentsAreDroppedWhenAsked) {
  ThreePieces t;
  const SplitReport rep = og::plan::split(t.lv, 900.0, FragmentPolicy::Drop);
  EXPECT_EQ(rep.policy, FragmentPolicy::Drop);
  ASSERT_EQ(rep.segments.size(), 2u);
  ASSERT_EQ(rep.fragments.size(), 2u);
  EXPECT_EQ(rep.fragments[0].label, 0);
  EXPECT_EQ(rep.fragments[1].label, 0);
  EXPECT_TRUE(rep.fragments[0].centroid_mm.isApprox(Eigen::Vector3d(11.5, 11.5, 29.5)));
  EXPECT_EQ(t.lv.at(10, 10, 29), 0);
  EXPECT_EQ(non_zero(t.lv), 400u * 25u);
  // A threshold of 0 keeps every piece.
  ThreePieces u;
  EXPECT_EQ(og::plan::split(u.lv, 0.0, FragmentPolicy::Drop).segments.size(), 4u);
}

TEST(OsteotomySplit, IsDeterministicAcrossThreadCounts) {
  const BoxCase b;
  LabelVolume a = mask_of(b.ct);
  PlaneCut cut;
  cut.point_mm = b.centre() + Eigen::Vector3d(0.3, -0.2, 0.37);
  cut.normal = {0.3, 0.2, 1};
  cut.radius_mm = 9;
  og::plan::apply_cut(a, cut, 1);
  cut.point_mm.z() += 6;
  cut.radius_mm = 100;
  og::plan::apply_cut(a, cut, 1);
  LabelVolume c = a;
  const SplitReport ra = og::plan::split(a, 5.0, FragmentPolicy::MergeIntoLargestNeighbour, 2.0, 1);
  const SplitReport rc = og::plan::split(c, 5.0, FragmentPolicy::MergeIntoLargestNeighbour, 2.0, 4);
  EXPECT_EQ(a.labels, c.labels);
  ASSERT_EQ(ra.segments.size(), rc.segments.size());
  for (size_t s = 0; s < ra.segments.size(); ++s) {
    EXPECT_EQ(ra.segments[s].voxels, rc.segments[s].voxels);
    EXPECT_EQ(ra.segments[s].centroid_mm, rc.segments[s].centroid_mm);
  }
}

// ---------------------------------------------------------------------------------------------
// Segment surfaces and label look-up

TEST(OsteotomySegment, SurfaceIsWatertightAndTouchingTheGridBorderIsClosed) {
  // Bone filling the grid to its border on every side: pad_border closes it.
  const og::Volume ct = make_ct({12, 10, 8}, {0.7, 0.8, 1.3}, mirrored(), {3, 4, 5}, [](int, int, int) { return true; });
  LabelVolume lv = mask_of(ct);
  const SplitReport rep = og::plan::split(lv, 0, FragmentPolicy::Drop);
  ASSERT_EQ(rep.segments.size(), 1u);
  expect_surface_matches(lv, rep.segments[0]);
  const og::Mesh smooth = og::plan::segment_surface(lv, 1, 0, 5);
  EXPECT_TRUE(og::mesh_topology(smooth).watertight());
  EXPECT_GT(og::mesh_signed_volume_mm3(smooth), 0);
  // Progress reaches 1; a cancelled job stops with og::Cancelled.
  og::Progress progress;
  og::plan::segment_surface(lv, 1, 0, 0, &progress);
  EXPECT_FLOAT_EQ(progress.get(), 1.0f);
  og::Progress cancelled;
  cancelled.cancel = true;
  EXPECT_THROW(og::plan::segment_surface(lv, 1, 0, 0, &cancelled), og::Cancelled);
  // A point outside the grid, 0.7 mm beyond the first column of voxel centres.
  EXPECT_EQ(og::plan::label_at(lv, lv.position_mm(-1, 5, 4)), 1);
}

TEST(OsteotomySegment, LabelAtFindsTheSegmentFromJustOutsideIt) {
  const BoxCase b;
  LabelVolume lv = mask_of(b.ct);
  PlaneCut cut;
  cut.point_mm = b.centre() + Eigen::Vector3d(0.3, -0.2, 0.37);
  cut.normal = {0, 0, 1};
  cut.radius_mm = 100;
  og::plan::apply_cut(lv, cut);
  const SplitReport rep = og::plan::split(lv, 0, FragmentPolicy::Drop);
  ASSERT_EQ(rep.segments.size(), 2u);
  const uint16_t top = rep.segments[0].centroid_mm.z() > cut.point_mm.z() ? 1 : 2;
  const uint16_t bottom = top == 1 ? 2 : 1;
  // Inside.
  EXPECT_EQ(og::plan::label_at(lv, rep.segments[0].centroid_mm), 1);
  // On the box's top face (half a voxel beyond the last centre), and 1 mm above it.
  const Eigen::Vector3d top_face = b.centre() + Eigen::Vector3d(0, 0, b.z_max() - b.centre().z());
  EXPECT_EQ(og::plan::label_at(lv, top_face), top);
  EXPECT_EQ(og::plan::label_at(lv, top_face + Eigen::Vector3d(0, 0, 1.0)), top);
  // Half a millimetre below the bottom face.
  const Eigen::Vector3d bottom_face = b.centre() + Eigen::Vector3d(0, 0, b.z_min() - b.centre().z());
  EXPECT_EQ(og::plan::label_at(lv, bottom_face - Eigen::Vector3d(0, 0, 0.5)), bottom);
  // Nothing within the radius.
  EXPECT_EQ(og::plan::label_at(lv, top_face + Eigen::Vector3d(0, 0, 3.0)), 0);
  EXPECT_EQ(og::plan::label_at(lv, top_face + Eigen::Vector3d(0, 0, 3.0), 4.0), top);
  EXPECT_EQ(og::plan::label_at(lv, Eigen::Vector3d(1e6, 0, 0)), 0);
}

// ---------------------------------------------------------------------------------------------
// Argument checks

TEST(OsteotomyCut, BadArgumentsThrowNamingTheValue) {
  const BoxCase b;
  LabelVolume lv = mask_of(b.ct);
  EXPECT_NE(argument_error_of([&] { og::plan::bone_mask(b.ct, 500.0f, 200.0f); }).find("500"), std::string::npos);
  EXPECT_NE(argument_error_of([&] { og::plan::bone_mask(b.ct, 226.0f, 3071.0f, -0.5); }).find("-0.5"), std::string::npos);
  EXPECT_NE(argument_error_of([&] { og::plan::bone_mask(b.ct, 226.0f, 3071.0f, 0.005); }).find("0.005"), std::string::npos);
  EXPECT_NE(argument_error_of([&] { og::plan::bone_mask(b.ct, NAN, 3071.0f); }).find("nan"), std::string::npos);

  PlaneCut unbounded;
  unbounded.point_mm = b.centre();
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, unbounded); }).find("unbounded"), std::string::npos);
  PlaneCut both = unbounded;
  both.radius_mm = 5;
  both.polygon_mm = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, both); }).find("both"), std::string::npos);
  PlaneCut two = unbounded;
  two.polygon_mm = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, two); }).find("2 points"), std::string::npos);
  PlaneCut flat = unbounded;
  flat.polygon_mm = {{0, 0, 0}, {1, 0, 5}, {2, 0, -3}};  // collinear once projected along z
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, flat); }).find("no area"), std::string::npos);
  PlaneCut no_normal = unbounded;
  no_normal.radius_mm = 5;
  no_normal.normal = Eigen::Vector3d::Zero();
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, no_normal); }).find("normal"), std::string::npos);
  PlaneCut no_kerf = unbounded;
  no_kerf.radius_mm = 5;
  no_kerf.kerf_mm = 0;
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, no_kerf); }).find("kerf = 0"), std::string::npos);
  PlaneCut negative_radius = unbounded;
  negative_radius.radius_mm = -3;
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, negative_radius); }).find("-3"), std::string::npos);

  CurveCut curve;
  curve.points_mm = {{0, 0, 0}};
  curve.depth_mm = 5;
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, curve); }).find("1 points"), std::string::npos);
  curve.points_mm.push_back({1, 0, 0});
  curve.depth_mm = 0;
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, curve); }).find("depth = 0"), std::string::npos);
  curve.depth_mm = 5;
  curve.direction = Eigen::Vector3d::Zero();
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, curve); }).find("direction"), std::string::npos);
  curve.direction = {0, 0, 1};
  curve.kerf_mm = -1;
  EXPECT_NE(argument_error_of([&] { og::plan::apply_cut(lv, curve); }).find("kerf = -1"), std::string::npos);

  EXPECT_NE(argument_error_of([&] { og::plan::split(lv, -1.0, FragmentPolicy::Drop); }).find("-1"), std::string::npos);
  EXPECT_NE(argument_error_of([&] { og::plan::segment_surface(lv, 0); }).find("label 0"), std::string::npos);
  EXPECT_NE(argument_error_of([&] { og::plan::segment_surface(lv, 42); }).find("42"), std::string::npos);
  EXPECT_NE(argument_error_of([&] { og::plan::label_at(lv, b.centre(), -2.0); }).find("-2"), std::string::npos);
  LabelVolume broken = lv;
  broken.labels.pop_back();
  EXPECT_NE(argument_error_of([&] { og::plan::split(broken, 0, FragmentPolicy::Drop); }).find("labels"), std::string::npos);
  // Nothing was cut by the rejected calls.
  EXPECT_EQ(non_zero(lv), b.voxels());
}

// ---------------------------------------------------------------------------------------------
// The sample CT

TEST(OsteotomySample, BoundedLeFortIPlaneSeparatesTheMaxilla) {
  const std::string path = og::sample_case_path();
  if (!std::filesystem::exists(path)) GTEST_FAIL() << "sample case missing at " << path << ": run tools/fetch-sample.sh";
  const og::Volume ct = og::read_inv3(path);
  LabelVolume lv = og::plan::bone_mask(ct, 226.0f, 3071.0f);
  constexpr double kMinFragmentMm3 = 100.0;
  LabelVolume before = lv;
  const SplitReport rep0 = og::plan::split(before, kMinFragmentMm3, FragmentPolicy::Drop);

  // Le Fort I level: an axial plane 26.6 mm above slice 0 (the occlusal plane), bounded by a
  // polygon around the maxilla, from behind the pterygoid plates (row 138) to in front of the face,
  // wide enough laterally for the zygomatic buttresses but narrower behind (rows < 168) so the
  // coronoid processes stay whole. Corners as (column i, row j) of the CT grid.
  const std::vector<std::array<double, 2>> corners_ij = {{92, 138}, {170, 138}, {172, 168}, {186, 176},
                                                         {186, 245}, {76, 245}, {76, 176},  {90, 168}};
  PlaneCut lefort;
  lefort.point_mm = ct.position_mm(131, 192, 0) + Eigen::Vector3d(0, 0, 26.6);
  lefort.normal = {0, 0, 1};
  lefort.kerf_mm = 1.0;
  for (const auto& c : corners_ij) lefort.polygon_mm.push_back(ct.position_mm(c[0], c[1], 0));
  og::plan::apply_cut(lv, lefort);
  const SplitReport rep = og::plan::split(lv, kMinFragmentMm3, FragmentPolicy::Drop);
  EXPECT_GT(rep.segments.size(), rep0.segments.size());

  // The upper incisors (low slices, front of the arch) and the vertex are now in different segments.
  const uint16_t maxilla = og::plan::label_at(lv, ct.position_mm(128, 215, 2), 4.0);
  const uint16_t skull = og::plan::label_at(lv, ct.position_mm(128, 128, 100), 6.0);
  ASSERT_NE(maxilla, 0);
  ASSERT_NE(skull, 0);
  EXPECT_NE(maxilla, skull);
  EXPECT_EQ(skull, 1);
  EXPECT_GT(rep.segments[maxilla - 1u].volume_mm3, 15e3);
  EXPECT_LT(rep.segments[maxilla - 1u].volume_mm3, 50e3);

  for (const auto& s : rep.segments) {
    const og::Mesh m = og::plan::segment_surface(lv, s.label);
    const og::MeshTopology topo = og::mesh_topology(m);
    EXPECT_TRUE(topo.watertight()) << "segment " << s.label;
    EXPECT_NEAR(og::mesh_signed_volume_mm3(m), s.volume_mm3, og::mesh_area_mm2(m) * lv.spacing_mm.minCoeff())
        << "segment " << s.label;
  }
}
