// The segments' surfaces are the bone's surface (issue 18): on the sample Le Fort I plan, each
// segment's mesh coincides with the whole-bone iso-surface away from the cuts, and the segments
// with the kerf make up the bone's volume. Distances are measured with Embree's own BVH point query
// (rtcPointQuery) and a point-triangle distance written here (Ericson, Real-Time Collision
// Detection, 5.1.5), not with the code under test; volumes by the divergence theorem, here too.
#include <embree3/rtcore.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <numeric>

#include "../engine/test_support.h"
#include "engine/isosurface.h"
#include "engine/mesh_ops.h"
#include "planning/plan_replay.h"
#include "planning/plan_script.h"

namespace og::plan {
namespace {

using V3 = Eigen::Vector3d;

// Closest point to p on triangle abc (Ericson 5.1.5).
V3 closest_on_triangle(const V3& p, const V3& a, const V3& b, const V3& c) {
  const V3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const V3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const V3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Distance from points to a mesh, through an Embree BVH over its triangles.
class Distance {
 public:
  explicit Distance(const Mesh& m) : mesh_(m) {
    device_ = rtcNewDevice(nullptr);
    scene_ = rtcNewScene(device_);
    RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), m.vertex_count()));
    for (size_t i = 0; i < m.vertex_count(); ++i)
      for (int a = 0; a < 3; ++a) vb[3 * i + size_t(a)] = m.positions_mm[i][a];
    auto* ib = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), m.triangle_count()));
    for (size_t t = 0; t < m.triangle_count(); ++t)
      for (int a = 0; a < 3; ++a) ib[3 * t + size_t(a)] = m.triangles[t][size_t(a)];
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene_, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(scene_);
  }
  ~Distance() {
    rtcReleaseScene(scene_);
    rtcReleaseDevice(device_);
  }
  Distance(const Distance&) = delete;
  Distance& operator=(const Distance&) = delete;

  /// Distance (mm) from p to the mesh, or `radius_mm` when nothing is nearer.
  double operator()(const V3& p, float radius_mm) const {
    RTCPointQuery q;
    q.x = float(p.x());
    q.y = float(p.y());
    q.z = float(p.z());
    q.radius = radius_mm;
    q.time = 0;
    RTCPointQueryContext ctx;
    rtcInitPointQueryContext(&ctx);
    Query self{this, p};
    rtcPointQuery(scene_, &q, &ctx, &Distance::visit, &self);
    return double(q.radius);
  }

 private:
  struct Query {
    const Distance* d;
    V3 p;
  };
  static bool visit(RTCPointQueryFunctionArguments* args) {
    const auto* q = static_cast<const Query*>(args->userPtr);
    const Mesh& m = q->d->mesh_;
    const auto& t = m.triangles[args->primID];
    const V3 c = closest_on_triangle(q->p, m.positions_mm[t[0]].cast<double>(), m.positions_mm[t[1]].cast<double>(),
                                     m.positions_mm[t[2]].cast<double>());
    const double d = (c - q->p).norm();
    if (d < double(args->query->radius)) {
      args->query->radius = float(d);
      return true;
    }
    return false;
  }
  const Mesh& mesh_;
  RTCDevice device_;
  RTCScene scene_;
};

double volume_mm3(const Mesh& m) {
  double v = 0;
  for (const auto& t : m.triangles)
    v += m.positions_mm[t[0]].cast<double>().dot(m.positions_mm[t[1]].cast<double>().cross(m.positions_mm[t[2]].cast<double>()));
  return v / 6.0;
}

// The mesh's connected components (triangles sharing a vertex), each as its own mesh.
std::vector<Mesh> components(const Mesh& m) {
  std::vector<uint32_t> parent(m.vertex_count());
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const auto& t : m.triangles) {
    const uint32_t a = find(t[0]);
    parent[find(t[1])] = a;
    parent[find(t[2])] = a;
  }
  std::vector<int> comp_of(m.vertex_count(), -1);
  std::vector<Mesh> out;
  std::vector<std::vector<uint32_t>> remap;
  for (const auto& t : m.triangles) {
    const uint32_t root = find(t[0]);
    if (comp_of[root] < 0) {
      comp_of[root] = int(out.size());
      out.emplace_back();
      remap.emplace_back(m.vertex_count(), UINT32_MAX);
    }
    Mesh& c = out[size_t(comp_of[root])];
    auto& rm = remap[size_t(comp_of[root])];
    std::array<uint32_t, 3> nt{};
    for (int a = 0; a < 3; ++a) {
      const uint32_t v = t[size_t(a)];
      if (rm[v] == UINT32_MAX) {
        rm[v] = uint32_t(c.positions_mm.size());
        c.positions_mm.push_back(m.positions_mm[v]);
      }
      nt[size_t(a)] = rm[v];
    }
    c.triangles.push_back(nt);
  }
  return out;
}

std::vector<Operation> sample_plan() {
  const std::string path = std::string(OG_SOURCE_DIR) + "/assets/plans/lefort1_sample.ogplan";
  std::ifstream in(path);
  return parse_script(std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>()));
}

// A ball of bone whose CT value falls linearly with the radius (226 HU at r = 12 mm), cut in two
// through its centre. Away from the cut each half's surface lies on the 12 mm sphere, on the CT's
// anisotropic grid and on a resampled 0.5 mm grid alike (the marching cubes' error on a field
// linear in r, and trilinear interpolation's h^2 / 8R, are both a few hundredths of a millimetre).
TEST(SegmentSurfaces, TheHalvesOfACutBallLieOnItsIsoSurfaceOnTheCtGridAndOnAResampledGrid) {
  const V3 c(20.3, 19.7, 21.1);
  const double r_iso = 12.0;
  auto ct = std::make_shared<Volume>(test::make_volume({44, 44, 30}, V3(0.95, 0.95, 1.5), [&](const V3& p) {
    return std::clamp(226.0 + 200.0 * (r_iso - (p - c).norm()), -1000.0, 1500.0);
  }));
  for (const char* resample : {"", " resample 0.5"}) {
    SCOPED_TRACE(resample[0] ? "resampled to 0.5 mm" : "CT grid");
    char script[512];
    std::snprintf(script, sizeof script,
                  "threshold 226 3071%s\ncut plane mid point %g %g %g normal 0 0 1 radius 30 kerf 1.5\nsplit min-fragment 1\n"
                  "name top at %g %g %g\nname bottom at %g %g %g\n",
                  resample, c.x(), c.y(), c.z(), c.x(), c.y(), c.z() + 8, c.x(), c.y(), c.z() - 8);
    ReplayOptions opt;
    opt.volume = ct;
    opt.collisions = false;
    const CaseResult r = replay(parse_script(script), opt);
    ASSERT_EQ(r.segments.size(), 2u);
    for (const CaseSegment& s : r.segments) {
      ASSERT_TRUE(s.mesh && !s.mesh->empty()) << s.name;
      std::vector<double> d;
      for (const auto& p : s.mesh->positions_mm)
        if (std::abs(double(p.z()) - c.z()) > 3.0) d.push_back(std::abs((p.cast<double>() - c).norm() - r_iso));
      ASSERT_GT(d.size(), 200u) << s.name;
      std::sort(d.begin(), d.end());
      std::printf("%s%s: %zu vertices off the cut, median %.4f mm, max %.4f mm from the sphere\n", s.name.c_str(), resample,
                  d.size(), d[d.size() / 2], d.back());
      EXPECT_LE(d[d.size() / 2], 0.02) << s.name;
      EXPECT_LE(d.back(), 0.06) << s.name;
      // Closed at the cut: a watertight cap of the ball whose flat face lies between the first
      // voxel layer the kerf kept (centres more than 0.75 mm from the plane) and half a layer
      // nearer the plane (the crossing towards a cleared voxel lies in between).
      const MeshTopology topo = mesh_topology(*s.mesh);
      EXPECT_TRUE(topo.watertight()) << s.name;
      const double dz = r.labels->spacing_mm.z();
      const bool top = s.name == "top";
      const double kept = top ? std::ceil((c.z() + 0.75) / dz) * dz - c.z() : c.z() - std::floor((c.z() - 0.75) / dz) * dz;
      auto cap_mm3 = [&](double h) { return M_PI * (r_iso - h) * (r_iso - h) * (2 * r_iso + h) / 3.0; };
      const double v = volume_mm3(*s.mesh);
      std::printf("  volume %.1f mm3, between %.1f and %.1f\n", v, cap_mm3(kept), cap_mm3(kept - dz / 2));
      EXPECT_GT(v, cap_mm3(kept) * 0.99) << s.name;
      EXPECT_LT(v, cap_mm3(kept - dz / 2) * 1.01) << s.name;
    }
  }
}

TEST(SegmentSurfaces, OnTheSamplePlanTheSegmentsAreTheBoneSurfaceAwayFromTheCutsAndTheBoneWithTheKerf) {
  OG_REQUIRE_SAMPLE(sample);
  const std::vector<Operation> ops = sample_plan();
  ReplayOptions opt;
  opt.base_dir = std::string(OG_SOURCE_DIR) + "/assets/plans";
  opt.collisions = false;
  const CaseResult r = replay(ops, opt);
  ASSERT_TRUE(r.volume && r.labels);
  // Exactly the four segments of the plan: the head holder left out, no stray fragment.
  std::vector<std::string> names;
  for (const CaseSegment& s : r.segments) names.push_back(s.name);
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"maxilla", "ramus-L", "ramus-R", "skull"}));
  ASSERT_EQ(r.left_out.size(), 2u);
  for (const BonePart& b : r.left_out) {
    EXPECT_GT(b.volume_mm3, 20000.0);
    EXPECT_TRUE(b.at_scan_edge);
  }

  // The whole-bone surface, as the window draws it before a split.
  IsoSurfaceOptions io;
  io.iso = r.threshold_lo_hu;
  const Mesh whole = extract_isosurface(*r.volume, io);

  // The cut planes (infinite: a conservative "near a cut").
  std::vector<std::pair<V3, V3>> planes;
  for (const Operation& op : ops)
    if (const auto* c = std::get_if<OpCutPlane>(&op.op)) planes.emplace_back(c->point_mm, c->normal.normalized());
  ASSERT_EQ(planes.size(), 4u);
  auto away_from_cuts = [&](const V3& p) {
    for (const auto& [p0, n] : planes)
      if (std::abs(n.dot(p - p0)) < 3.0) return false;
    return true;
  };

  const Distance to_whole(whole);
  double segments_mm3 = 0;
  Mesh all;  // every segment's surface, for the whole-bone components they account for
  for (const CaseSegment& s : r.segments) {
    ASSERT_TRUE(s.mesh && !s.mesh->empty()) << s.name;
    const double v = volume_mm3(*s.mesh);
    segments_mm3 += v;
    std::vector<double> d;
    for (const auto& p : s.mesh->positions_mm)
      if (away_from_cuts(p.cast<double>())) d.push_back(to_whole(p.cast<double>(), 10.0f));
    ASSERT_GT(d.size(), 100u) << s.name;
    std::nth_element(d.begin(), d.begin() + std::ptrdiff_t(d.size() / 2), d.end());
    const double median = d[d.size() / 2];
    std::sort(d.begin(), d.end());
    std::printf("%-10s %9.1f mm3, %zu vertices away from the cuts: median %.4f mm, 95th %.4f mm, max %.4f mm\n",
                s.name.c_str(), v, d.size(), median, d[d.size() * 95 / 100], d.back());
    EXPECT_LE(median, 0.02) << s.name;
    const uint32_t base = uint32_t(all.positions_mm.size());
    all.positions_mm.insert(all.positions_mm.end(), s.mesh->positions_mm.begin(), s.mesh->positions_mm.end());
    for (const auto& t : s.mesh->triangles) all.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  }

  // The whole-bone components the segments account for (a part left out, the head holder, is not).
  const Distance to_segments(all);
  double bone_mm3 = 0, left_out_mm3 = 0;
  for (const Mesh& c : components(whole)) {
    size_t near = 0;
    for (size_t i = 0; i < c.vertex_count(); i += 7) near += to_segments(c.positions_mm[i].cast<double>(), 1.0f) < 0.05 ? 1 : 0;
    (near > 0 ? bone_mm3 : left_out_mm3) += volume_mm3(c);
  }
  // The kerf: bone voxels the cuts cleared (no segment holds them, a split of the plan's bone
  // before its first cut does).
  std::vector<Operation> uncut;
  for (const Operation& op : ops) {
    if (std::holds_alternative<OpCutPlane>(op.op)) break;
    uncut.push_back(op);
  }
  for (const Operation& op : ops)
    if (std::holds_alternative<OpSplit>(op.op)) uncut.push_back(op);
  ReplayOptions uo = opt;
  uo.surfaces = false;
  const CaseResult u = replay(uncut, uo);
  size_t kerf_voxels = 0;
  for (size_t i = 0; i < r.labels->labels.size(); ++i) kerf_voxels += (r.labels->labels[i] == 0 && u.labels->labels[i] != 0) ? 1 : 0;
  const double kerf_mm3 = double(kerf_voxels) * r.labels->voxel_volume_mm3();
  std::printf("whole bone %.1f mm3 (+ %.1f mm3 left out), segments %.1f mm3 + kerf %.1f mm3 = %.1f mm3 (%+.2f %%)\n", bone_mm3,
              left_out_mm3, segments_mm3, kerf_mm3, segments_mm3 + kerf_mm3, 100.0 * (segments_mm3 + kerf_mm3 - bone_mm3) / bone_mm3);
  EXPECT_NEAR(segments_mm3 + kerf_mm3, bone_mm3, 0.01 * bone_mm3);
}

}  // namespace
}  // namespace og::plan
