// Plan exports: a small case built by hand (three segments with known planned moves, five
// landmarks, an NHP-like anatomical frame) is exported and every file is read back through an
// independent path: STL through read_stl, the .glb through tinygltf's loader with the node
// transforms composed here (quaternions expanded by their closed form), the CSV and the ITK .tfm
// files with small parsers written here, the navigation plan as JSON. Malformed plans written by
// hand must each give an og::IoError naming the file and the field; failed writes must leave the
// earlier export intact.
#include <gtest/gtest.h>

#include "../engine/test_support.h"
#include <sys/wait.h>
#include <unistd.h>
#include <grp.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "engine/error.h"
#include "engine/gltf_scene.h"
#include "engine/mesh_io.h"
#include "engine/mesh_ops.h"
#include "planning/plan_export.h"

// tinygltf's own loader reads the scene back; its implementation is compiled into og_engine.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wconversion"
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#include <tiny_gltf.h>
#pragma GCC diagnostic pop

namespace fs = std::filesystem;
using og::plan::CaseResult;
using og::plan::CaseSegment;
using og::plan::NavigationPlan;

using og::test::io_error_of;

namespace {

using Scratch = og::test::TempFolder;

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << text;
  ASSERT_TRUE(out.good()) << path;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

constexpr double kDeg = std::numbers::pi / 180.0;

/// Rotation by angle_deg about the line through `c` along `axis`, then a translation by `t`.
Eigen::Isometry3d move(const Eigen::Vector3d& c, const Eigen::Vector3d& axis, double angle_deg, const Eigen::Vector3d& t) {
  return Eigen::Translation3d(t) * Eigen::Translation3d(c) * Eigen::AngleAxisd(angle_deg * kDeg, axis.normalized()) *
         Eigen::Translation3d(-c);
}

struct Fixture {
  CaseResult r;
  std::map<std::string, Eigen::Isometry3d> T;              // segment -> T_plan_init
  std::map<std::string, Eigen::Vector3d> initial;          // landmark -> initial CT position
  std::map<std::string, std::string> segment_of;           // landmark -> segment
  Eigen::Matrix3d R_anat_ct;
};

/// Three segments (a box, an icosphere with normals, a box that stays), five landmarks (one whose
/// initial position is missing from initial_landmarks, one on no segment), an NHP-like frame.
Fixture make_case() {
  Fixture f;
  auto add_segment = [&](const std::string& name, og::Mesh mesh, const Eigen::Isometry3d& T, Eigen::Vector3f color) {
    CaseSegment s;
    s.name = name;
    s.mesh = std::make_shared<const og::Mesh>(std::move(mesh));
    s.T_plan_init = T;
    s.color = color;
    f.r.segments.push_back(s);
    f.T[name] = T;
  };
  add_segment("maxilla", og::make_box({-20, -70, -10}, {20, -40, 5}),
              move({0, -55, 0}, {1, 0.2, 0}, 7, {2, -5, 3}), {0.95f, 0.55f, 0.45f});
  add_segment("mandible", og::make_icosphere(1, 12, {0, -50, -40}), move({0, -50, -40}, {1, 1, 0.2}, 170, {1, 2, -3}),
              {0.45f, 0.70f, 0.95f});
  add_segment("cranium base", og::make_box({-30, -20, 10}, {30, 40, 50}), Eigen::Isometry3d::Identity(), {0.93f, 0.89f, 0.80f});

  auto add_landmark = [&](const std::string& name, const Eigen::Vector3d& p, const std::string& seg, bool in_initial = true) {
    f.initial[name] = p;
    f.segment_of[name] = seg;
    const Eigen::Vector3d planned = seg.empty() ? p : Eigen::Vector3d(f.T[seg] * p);
    f.r.landmarks.add(name, planned, seg);
    if (in_initial) f.r.initial_landmarks.add(name, p, seg);
  };
  add_landmark("ANS", {0, -71, 0}, "maxilla");
  add_landmark("A", {0, -69, -6}, "maxilla", false);  // initial position to be derived
  add_landmark("Pog", {0, -62, -45}, "mandible");
  add_landmark("N", {0, -25, 48}, "cranium base");
  add_landmark("Free-1", {50, 50, 50}, "");

  // NHP-like: the CT axes renamed (x, y negated), then turned 10 deg about z, with an offset.
  Eigen::Matrix3d swap = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  f.R_anat_ct = Eigen::AngleAxisd(10 * kDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix() * swap;
  f.r.frame.T_anat_ct = Eigen::Isometry3d::Identity();
  f.r.frame.T_anat_ct.linear() = f.R_anat_ct;
  f.r.frame.T_anat_ct.translation() = Eigen::Vector3d(5, -7, 11);
  f.r.frame.source = "nhp";
  return f;
}

/// The documented glTF convention: a CT point (LPS, mm) is at 0.001 * M * p in glTF.
Eigen::Vector3d ct_to_gltf(const Eigen::Vector3d& p) {
  Eigen::Matrix3d M;
  M << 1, 0, 0,   // glTF x = patient left
      0, 0, 1,    // glTF y = superior
      0, -1, 0;   // glTF z = anterior
  return 0.001 * (M * p);
}

/// Closed-form rotation matrix of the unit quaternion (x, y, z, w).
Eigen::Matrix3d quat_matrix(double x, double y, double z, double w) {
  Eigen::Matrix3d R;
  R << 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),  //
      2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),   //
      2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y);
  return R;
}

/// T * R * S of explicit TRS values (glTF's node convention).
Eigen::Matrix4d trs(const std::vector<double>& t, const std::vector<double>& q, const std::vector<double>& s) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d R = q.empty() ? Eigen::Matrix3d::Identity() : quat_matrix(q[0], q[1], q[2], q[3]);
  const Eigen::Vector3d S = s.empty() ? Eigen::Vector3d::Ones() : Eigen::Vector3d(s[0], s[1], s[2]);
  m.topLeftCorner<3, 3>() = R * S.asDiagonal();
  if (!t.empty()) m.topRightCorner<3, 1>() = Eigen::Vector3d(t[0], t[1], t[2]);
  return m;
}

Eigen::Matrix4d node_local(const tinygltf::Node& n) {
  if (!n.matrix.empty()) {
    Eigen::Matrix4d m;
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) m(r, c) = n.matrix[size_t(c * 4 + r)];  // column-major
    return m;
  }
  return trs(n.translation, n.rotation, n.scale);
}

/// Floats of an accessor (tightly packed float components), read from the buffer bytes.
std::vector<float> accessor_floats(const tinygltf::Model& m, int index) {
  const tinygltf::Accessor& a = m.accessors[size_t(index)];
  EXPECT_EQ(a.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  const tinygltf::BufferView& v = m.bufferViews[size_t(a.bufferView)];
  const size_t n = a.count * size_t(tinygltf::GetNumComponentsInType(uint32_t(a.type)));
  std::vector<float> out(n);
  std::memcpy(out.data(), m.buffers[size_t(v.buffer)].data.data() + v.byteOffset + a.byteOffset, n * 4);
  return out;
}

int node_named(const tinygltf::Model& m, const std::string& name) {
  for (size_t i = 0; i < m.nodes.size(); ++i)
    if (m.nodes[i].name == name) return int(i);
  ADD_FAILURE() << "no node named " << name;
  return -1;
}

/// Parent index of each node (-1 for roots).
std::vector<int> parents(const tinygltf::Model& m) {
  std::vector<int> p(m.nodes.size(), -1);
  for (size_t i = 0; i < m.nodes.size(); ++i)
    for (int c : m.nodes[i].children) p[size_t(c)] = int(i);
  return p;
}

/// World matrix of node `i`, with `override_local` used for node `which` when given.
Eigen::Matrix4d world(const tinygltf::Model& m, int i, int which = -1, const Eigen::Matrix4d* override_local = nullptr) {
  const std::vector<int> p = parents(m);
  Eigen::Matrix4d w = Eigen::Matrix4d::Identity();
  for (int k = i; k >= 0; k = p[size_t(k)]) w = ((k == which && override_local) ? *override_local : node_local(m.nodes[size_t(k)])) * w;
  return w;
}

Eigen::Vector3d apply(const Eigen::Matrix4d& m, const Eigen::Vector3d& p) { return (m * p.homogeneous()).head<3>(); }

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep)) out.push_back(cur);
  if (!s.empty() && s.back() == sep) out.push_back("");
  return out;
}

/// A tiny reader of ITK text transform files: checks the header, skips '#' lines, reads one
/// AffineTransform_double_3_3 and returns it as the point map x -> A (x - c) + c + t.
Eigen::Matrix4d read_itk_affine(const std::string& path) {
  std::istringstream in(read_text(path));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "#Insight Transform File V1.0") << path;
  std::vector<double> params, fixed;
  std::string type;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const size_t colon = line.find(':');
    EXPECT_NE(colon, std::string::npos) << line;
    const std::string key = line.substr(0, colon);
    std::istringstream values(line.substr(colon + 1));
    if (key == "Transform") values >> type;
    else {
      std::vector<double>& dst = key == "Parameters" ? params : fixed;
      for (double v; values >> v;) dst.push_back(v);
    }
  }
  EXPECT_EQ(type, "AffineTransform_double_3_3") << path;
  EXPECT_EQ(params.size(), 12u) << path;
  EXPECT_EQ(fixed.size(), 3u) << path;
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  if (params.size() != 12 || fixed.size() != 3) return m;
  Eigen::Matrix3d A;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) A(r, c) = params[size_t(3 * r + c)];
  const Eigen::Vector3d t(params[9], params[10], params[11]), c(fixed[0], fixed[1], fixed[2]);
  m.topLeftCorner<3, 3>() = A;
  m.topRightCorner<3, 1>() = t + c - A * c;
  return m;
}

// ---- file names -----------------------------------------------------------------------------------

TEST(PlanExport, SegmentFileNameKeepsLettersDigitsDashUnderscore) {
  EXPECT_EQ(og::plan::segment_file_name("maxilla"), "maxilla");
  EXPECT_EQ(og::plan::segment_file_name("Le Fort I/maxilla.v2"), "Le_Fort_I_maxilla_v2");
  EXPECT_EQ(og::plan::segment_file_name("seg-3_b"), "seg-3_b");
  EXPECT_EQ(og::plan::segment_file_name(""), "segment");
  EXPECT_EQ(og::plan::segment_file_name("\xc3\xa9"), "__");  // UTF-8 bytes, one '_' each
}

// ---- the files ------------------------------------------------------------------------------------

TEST(PlanExport, WritesEveryFileAndNothingElse) {
  Scratch dir;
  const Fixture f = make_case();
  og::plan::write_exports(f.r, dir.file("out"));
  std::vector<std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir.path() / "out"))
    if (e.is_regular_file()) files.push_back(fs::relative(e.path(), dir.path() / "out").string());
  std::sort(files.begin(), files.end());
  const std::vector<std::string> expected = {
      "case.glb", "landmark-movements.csv", "navigation-plan.json",
      "planned/cranium_base.stl", "planned/mandible.stl", "planned/maxilla.stl",
      "segments/cranium_base.stl", "segments/mandible.stl", "segments/maxilla.stl",
      "transforms/cranium_base.inverse.tfm", "transforms/cranium_base.tfm", "transforms/mandible.inverse.tfm",
      "transforms/mandible.tfm", "transforms/maxilla.inverse.tfm", "transforms/maxilla.tfm"};
  EXPECT_EQ(files, expected);

  Scratch dir2;  // without the initial meshes (write_case writes them)
  og::plan::ExportOptions o;
  o.initial_meshes = false;
  og::plan::write_exports(f.r, dir2.file("out"), o);
  EXPECT_FALSE(fs::exists(dir2.path() / "out" / "segments"));
  EXPECT_TRUE(fs::exists(dir2.path() / "out" / "planned" / "maxilla.stl"));
}

TEST(PlanExport, PlannedStlIsTheInitialMeshMovedByTPlanInit) {
  Scratch dir;
  const Fixture f = make_case();
  og::plan::write_exports(f.r, dir.file("out"));
  for (const CaseSegment& s : f.r.segments) {
    const std::string file = og::plan::segment_file_name(s.name);
    const og::Mesh initial = og::read_stl(dir.file("out/segments/" + file + ".stl"));
    const og::Mesh planned = og::read_stl(dir.file("out/planned/" + file + ".stl"));
    ASSERT_EQ(planned.triangle_count(), s.mesh->triangle_count()) << s.name;
    ASSERT_EQ(initial.triangle_count(), s.mesh->triangle_count()) << s.name;
    const Eigen::Isometry3d& T = f.T.at(s.name);
    double worst = 0;
    for (size_t t = 0; t < planned.triangle_count(); ++t)
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d p0 = s.mesh->positions_mm[s.mesh->triangles[t][size_t(k)]].cast<double>();
        const Eigen::Vector3d p1 = planned.positions_mm[planned.triangles[t][size_t(k)]].cast<double>();
        const Eigen::Vector3d q0 = initial.positions_mm[initial.triangles[t][size_t(k)]].cast<double>();
        worst = std::max({worst, (p1 - T * p0).norm(), (q0 - p0).norm()});
      }
    EXPECT_LT(worst, 1e-4) << s.name;  // float32 STL coordinates ~100 mm
    // A rigid move keeps the enclosed volume and its sign (the winding).
    EXPECT_NEAR(og::mesh_signed_volume_mm3(planned), og::mesh_signed_volume_mm3(*s.mesh),
                1e-4 * std::abs(og::mesh_signed_volume_mm3(*s.mesh)))
        << s.name;
  }
}

TEST(PlanExport, GlbHasTheSegmentsAtTheirPlannedPositionsAndAnAnimationFromInitial) {
  Scratch dir;
  const Fixture f = make_case();
  og::plan::write_exports(f.r, dir.file("out"));
  tinygltf::Model m;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, dir.file("out/case.glb"))) << err;
  EXPECT_TRUE(err.empty()) << err;
  EXPECT_EQ(m.asset.version, "2.0");
  ASSERT_EQ(m.meshes.size(), 3u);
  ASSERT_EQ(m.nodes.size(), 1u + 3u + 5u);  // root, segments, landmarks
  ASSERT_EQ(m.scenes.size(), 1u);
  ASSERT_EQ(m.scenes[0].nodes, std::vector<int>{0});
  EXPECT_EQ(m.nodes[0].name, "orthoguide-case");

  ASSERT_EQ(m.animations.size(), 1u);
  const tinygltf::Animation& anim = m.animations[0];
  EXPECT_EQ(anim.name, "initial-to-planned");
  EXPECT_EQ(anim.channels.size(), 6u);  // translation + rotation per segment

  for (const CaseSegment& s : f.r.segments) {
    SCOPED_TRACE(s.name);
    const int ni = node_named(m, s.name);
    ASSERT_GE(ni, 0);
    const tinygltf::Node& node = m.nodes[size_t(ni)];
    ASSERT_GE(node.mesh, 0);
    const tinygltf::Mesh& mesh = m.meshes[size_t(node.mesh)];
    EXPECT_EQ(mesh.name, s.name);
    ASSERT_EQ(mesh.primitives.size(), 1u);
    const tinygltf::Primitive& prim = mesh.primitives[0];
    // Colour.
    ASSERT_GE(prim.material, 0);
    const auto& base = m.materials[size_t(prim.material)].pbrMetallicRoughness.baseColorFactor;
    ASSERT_EQ(base.size(), 4u);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(base[size_t(k)], s.color[k], 1e-6);
    // Vertices: the node as written = planned position; vertex k is s.mesh's vertex k.
    const std::vector<float> pos = accessor_floats(m, prim.attributes.at("POSITION"));
    ASSERT_EQ(pos.size(), 3 * s.mesh->vertex_count());
    const Eigen::Isometry3d& T = f.T.at(s.name);

    // The two keyframes, from the animation's samplers.
    std::vector<double> key_t[2], key_q[2];
    std::vector<float> times;
    for (const auto& ch : anim.channels) {
      if (ch.target_node != ni) continue;
      const tinygltf::AnimationSampler& smp = anim.samplers[size_t(ch.sampler)];
      EXPECT_EQ(smp.interpolation, "LINEAR");
      times = accessor_floats(m, smp.input);
      const std::vector<float> out = accessor_floats(m, smp.output);
      const size_t n = ch.target_path == "rotation" ? 4 : 3;
      ASSERT_EQ(out.size(), 2 * n) << ch.target_path;
      for (int k = 0; k < 2; ++k)
        (ch.target_path == "rotation" ? key_q : key_t)[k].assign(out.begin() + long(k * n), out.begin() + long((k + 1) * n));
    }
    ASSERT_EQ(times.size(), 2u);
    EXPECT_EQ(times[0], 0.0f);
    EXPECT_GT(times[1], 0.0f);
    ASSERT_EQ(key_t[0].size(), 3u);
    ASSERT_EQ(key_q[1].size(), 4u);
    const Eigen::Matrix4d key0 = trs(key_t[0], key_q[0], node.scale), key1 = trs(key_t[1], key_q[1], node.scale);
    const Eigen::Matrix4d W = world(m, ni), W0 = world(m, ni, ni, &key0), W1 = world(m, ni, ni, &key1);

    double worst_static = 0, worst0 = 0, worst1 = 0;
    for (size_t v = 0; v < s.mesh->vertex_count(); ++v) {
      const Eigen::Vector3d local(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2]);
      const Eigen::Vector3d p = s.mesh->positions_mm[v].cast<double>();
      worst_static = std::max(worst_static, (apply(W, local) - ct_to_gltf(T * p)).norm());
      worst0 = std::max(worst0, (apply(W0, local) - ct_to_gltf(p)).norm());
      worst1 = std::max(worst1, (apply(W1, local) - ct_to_gltf(T * p)).norm());
    }
    EXPECT_LT(worst_static, 1e-7);  // metres: 0.1 um
    EXPECT_LT(worst0, 1e-7);
    EXPECT_LT(worst1, 1e-7);
    // The first keyframe's rotation is the identity; the second is T_plan_init's (up to sign).
    EXPECT_NEAR(std::abs(key_q[0][3]), 1.0, 1e-7);
    const Eigen::Matrix3d R1 = quat_matrix(key_q[1][0], key_q[1][1], key_q[1][2], key_q[1][3]);
    EXPECT_LT((R1 - T.linear()).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_GE(key_q[1][3], 0.0);  // the short way round
  }

  // Landmarks: named empty nodes that follow their segment (initial at t = 0, planned as written).
  for (const auto& [name, p0] : f.initial) {
    SCOPED_TRACE(name);
    const int li = node_named(m, "landmark " + name);
    ASSERT_GE(li, 0);
    EXPECT_EQ(m.nodes[size_t(li)].mesh, -1);
    const std::string& seg = f.segment_of.at(name);
    const Eigen::Vector3d planned = seg.empty() ? p0 : Eigen::Vector3d(f.T.at(seg) * p0);
    EXPECT_LT((apply(world(m, li), Eigen::Vector3d::Zero()) - ct_to_gltf(planned)).norm(), 1e-9);
  }
}

TEST(PlanExport, RootNodeMakesSuperiorUpAndAnteriorForwardInMetres) {
  Scratch dir;
  const Fixture f = make_case();
  og::plan::write_exports(f.r, dir.file("out"));
  tinygltf::Model m;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&m, &err, &warn, dir.file("out/case.glb"))) << err;
  const Eigen::Matrix4d root = node_local(m.nodes[0]);
  // 100 mm superior (+z LPS) -> 0.1 m up (+y glTF); 100 mm anterior (-y LPS) -> +z glTF (the front).
  EXPECT_LT((apply(root, {0, 0, 100}) - Eigen::Vector3d(0, 0.1, 0)).norm(), 1e-12);
  EXPECT_LT((apply(root, {0, -100, 0}) - Eigen::Vector3d(0, 0, 0.1)).norm(), 1e-12);
  EXPECT_LT((apply(root, {100, 0, 0}) - Eigen::Vector3d(0.1, 0, 0)).norm(), 1e-12);
  EXPECT_GT((root.topLeftCorner<3, 3>().determinant()), 0);  // no mirror: windings stay outward
}

TEST(PlanExport, LandmarkMovementsCsvHasPositionsAndAnatomicalDeltas) {
  Scratch dir;
  const Fixture f = make_case();
  og::plan::write_exports(f.r, dir.file("out"));
  std::istringstream in(read_text(dir.file("out/landmark-movements.csv")));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.rfind("# ", 0), 0u) << line;
  std::getline(in, line);
  EXPECT_EQ(line,
            "name,segment,initial_x_mm,initial_y_mm,initial_z_mm,planned_x_mm,planned_y_mm,planned_z_mm,dx_mm,dy_mm,dz_mm,"
            "distance_mm");
  std::vector<std::string> names;
  while (std::getline(in, line)) {
    const std::vector<std::string> c = split(line, ',');
    ASSERT_EQ(c.size(), 12u) << line;
    names.push_back(c[0]);
    SCOPED_TRACE(c[0]);
    const Eigen::Vector3d p0 = f.initial.at(c[0]);
    const std::string& seg = f.segment_of.at(c[0]);
    EXPECT_EQ(c[1], seg);
    const Eigen::Vector3d p1 = seg.empty() ? p0 : Eigen::Vector3d(f.T.at(seg) * p0);
    const Eigen::Vector3d d = f.R_anat_ct * (p1 - p0);
    const double expected[11] = {p0.x(), p0.y(), p0.z(), p1.x(), p1.y(), p1.z(), d.x(), d.y(), d.z(), d.norm(), 0};
    for (int k = 0; k < 10; ++k) EXPECT_NEAR(std::stod(c[size_t(k + 2)]), expected[k], 1e-6) << "column " << k + 2;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"ANS", "A", "Pog", "N", "Free-1"}));
}

TEST(PlanExport, CsvDeltasUseTheAnatomicalAxes) {
  // A pure 2 mm move toward the patient's right (-x in LPS) with the plain CT frame reads dx = +2.
  CaseResult r;
  CaseSegment s;
  s.name = "maxilla";
  s.mesh = std::make_shared<const og::Mesh>(og::make_box({0, 0, 0}, {1, 1, 1}));
  s.T_plan_init = Eigen::Translation3d(-2, 0, 0) * Eigen::Isometry3d::Identity();
  r.segments.push_back(s);
  r.initial_landmarks.add("ANS", {0, 0, 0}, "maxilla");
  r.landmarks.add("ANS", {-2, 0, 0}, "maxilla");
  r.frame.T_anat_ct = Eigen::Isometry3d::Identity();
  r.frame.T_anat_ct.linear() = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  r.frame.source = "ct";
  Scratch dir;
  og::plan::write_exports(r, dir.file("out"));
  const std::string csv = read_text(dir.file("out/landmark-movements.csv"));
  EXPECT_TRUE(contains(csv, "\nANS,maxilla,0.000000,0.000000,0.000000,-2.000000,0.000000,0.000000,2.000000,0.000000,0.000000,2.000000\n"))
      << csv;
}

TEST(PlanExport, TfmAppliedAsSlicerDoesMovesInitialToPlanned) {
  Scratch dir;
  const Fixture f = make_case();
  og::plan::write_exports(f.r, dir.file("out"));
  for (const CaseSegment& s : f.r.segments) {
    SCOPED_TRACE(s.name);
    const std::string file = og::plan::segment_file_name(s.name);
    // ITK's file holds the resampling transform F (fixed -> moving); Slicer moves a model under
    // the node by F^-1. So F must map planned points to initial ones, and F^-1 initial to planned.
    const Eigen::Matrix4d F = read_itk_affine(dir.file("out/transforms/" + file + ".tfm"));
    const Eigen::Matrix4d G = read_itk_affine(dir.file("out/transforms/" + file + ".inverse.tfm"));
    const Eigen::Isometry3d& T = f.T.at(s.name);
    for (const Eigen::Vector3f& pf : s.mesh->positions_mm) {
      const Eigen::Vector3d p = pf.cast<double>();
      EXPECT_LT((apply(F, T * p) - p).norm(), 1e-9);
      EXPECT_LT((apply(F.inverse(), p) - T * p).norm(), 1e-9);
      EXPECT_LT((apply(G, p) - T * p).norm(), 1e-9);
    }
    const std::string text = read_text(dir.file("out/transforms/" + file + ".tfm"));
    EXPECT_TRUE(contains(text, "\nFixedParameters: 0 0 0\n")) << text;
    EXPECT_TRUE(contains(text, "3D Slicer")) << text;  // the explanation, as '#' comment lines
  }
}

// ---- the navigation plan --------------------------------------------------------------------------

TEST(NavigationPlan, RoundTripGivesTheCase) {
  Scratch dir;
  const Fixture f = make_case();
  og::plan::write_exports(f.r, dir.file("out"));
  const NavigationPlan plan = og::plan::read_navigation_plan(dir.file("out/navigation-plan.json"));
  EXPECT_EQ(plan.folder, dir.file("out"));
  EXPECT_EQ(plan.frame.source, "nhp");
  EXPECT_LT((plan.frame.T_anat_ct.matrix() - f.r.frame.T_anat_ct.matrix()).cwiseAbs().maxCoeff(), 1e-15);
  ASSERT_EQ(plan.segments.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    const auto& s = plan.segments[i];
    const CaseSegment& cs = f.r.segments[i];
    EXPECT_EQ(s.name, cs.name);
    const std::string file = og::plan::segment_file_name(cs.name);
    EXPECT_EQ(s.mesh, "segments/" + file + ".stl");
    EXPECT_EQ(s.planned_mesh, "planned/" + file + ".stl");
    EXPECT_TRUE(fs::is_regular_file(plan.file(s.mesh)));
    EXPECT_EQ(s.color, cs.color);
    EXPECT_TRUE(s.T_ct_initial.matrix().isIdentity(0));
    EXPECT_EQ(s.T_plan_init.matrix(), f.T.at(cs.name).matrix());  // exact: JSON keeps doubles
  }
  ASSERT_EQ(plan.points.size(), 5u);
  for (const auto& p : plan.points) {
    SCOPED_TRACE(p.name);
    const Eigen::Vector3d p0 = f.initial.at(p.name);
    EXPECT_EQ(p.segment, f.segment_of.at(p.name));
    EXPECT_LT((p.initial_ct_mm - p0).norm(), 1e-12);  // "A" derived through T^-1
    const Eigen::Vector3d p1 = p.segment.empty() ? p0 : Eigen::Vector3d(f.T.at(p.segment) * p0);
    EXPECT_LT((p.planned_ct_mm - p1).norm(), 1e-12);
  }
  // The JSON's fixed fields, read as plain JSON.
  const nlohmann::json j = nlohmann::json::parse(read_text(dir.file("out/navigation-plan.json")));
  EXPECT_EQ(j["format"], "orthoguide-navigation-plan");
  EXPECT_EQ(j["schema_version"], 1);
  EXPECT_EQ(j["units"], "mm");
  EXPECT_EQ(j["frame"], "CT (DICOM patient LPS)");
  EXPECT_EQ(j["segments"][0]["T_plan_init"][0][3], f.T.at("maxilla").matrix()(0, 3));  // rows: row-major
}

/// A valid plan written by hand: one segment moved 2 mm along +z, one landmark on it.
const char* kHandPlan = R"PLAN({
  "format": "orthoguide-navigation-plan",
  "schema_version": 1,
  "units": "mm",
  "frame": "CT (DICOM patient LPS)",
  "anatomical_frame": {"source": "ct", "T_anat_ct": [[-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
  "segments": [
    {"name": "maxilla", "mesh": "segments/maxilla.stl", "planned_mesh": "planned/maxilla.stl", "color": [1, 0.5, 0.25],
     "T_ct_initial": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
     "T_plan_init": [[0, -1, 0, 1], [1, 0, 0, 0], [0, 0, 1, 2], [0, 0, 0, 1]]},
    {"name": "skull", "mesh": null, "planned_mesh": null, "color": [0.9, 0.9, 0.8],
     "T_ct_initial": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
     "T_plan_init": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}
  ],
  "points_of_interest": [
    {"name": "ANS", "segment": "maxilla", "initial_ct_mm": [1, 2, 3], "planned_ct_mm": [-1, 1, 5]},
    {"name": "N", "segment": "", "initial_ct_mm": [0, -90, 60], "planned_ct_mm": [0, -90, 60]}
  ]
})PLAN";

TEST(NavigationPlan, HandWrittenPlanParses) {
  const NavigationPlan plan = og::plan::parse_navigation_plan(kHandPlan, "hand.json");
  ASSERT_EQ(plan.segments.size(), 2u);
  EXPECT_EQ(plan.segments[1].mesh, "");
  const Eigen::Vector3d p = plan.segments[0].T_plan_init * Eigen::Vector3d(1, 2, 3);  // (-2+1, 1, 5)
  EXPECT_EQ(p, Eigen::Vector3d(-1, 1, 5));
  EXPECT_EQ(plan.points[0].planned_ct_mm, p);
  EXPECT_EQ(plan.frame.T_anat_ct * Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(-1, -2, 3));
}

TEST(NavigationPlan, MalformedPlansNameTheFileAndTheField) {
  using J = nlohmann::ordered_json;
  const J base = J::parse(kHandPlan);
  struct Case {
    std::string what;
    std::function<void(J&)> edit;
    std::string field, problem;
  };
  const std::vector<Case> cases = {
      {"wrong format", [](J& j) { j["format"] = "orthoguide-case"; }, "format:", "is not"},
      {"newer version", [](J& j) { j["schema_version"] = 2; }, "schema_version:", "not a version"},
      {"version as text", [](J& j) { j["schema_version"] = "1"; }, "schema_version:", "not a version"},
      {"units", [](J& j) { j["units"] = "m"; }, "units:", "is not 'mm'"},
      {"frame", [](J& j) { j["frame"] = "RAS"; }, "frame:", "is not"},
      {"missing field", [](J& j) { j["segments"][0].erase("T_plan_init"); }, "segments[0].T_plan_init:", "missing"},
      {"unknown field", [](J& j) { j["segments"][1]["T_plan_int"] = 1; }, "segments[1].T_plan_int:", "unknown field"},
      {"missing list", [](J& j) { j.erase("points_of_interest"); }, "points_of_interest:", "missing"},
      {"scaled", [](J& j) { j["segments"][0]["T_plan_init"][0][1] = -1.01; }, "segments[0].T_plan_init:", "not a rotation"},
      {"reflection", [](J& j) { j["segments"][1]["T_plan_init"][2][2] = -1; }, "segments[1].T_plan_init:", "reflection"},
      {"last row", [](J& j) { j["segments"][1]["T_ct_initial"][3][0] = 0.5; }, "segments[1].T_ct_initial:", "last row"},
      {"3 rows", [](J& j) { j["anatomical_frame"]["T_anat_ct"].erase(3); }, "anatomical_frame.T_anat_ct:", "4 rows"},
      {"frame not rigid", [](J& j) { j["anatomical_frame"]["T_anat_ct"][0][0] = 2; }, "anatomical_frame.T_anat_ct:", "not a rotation"},
      {"frame source", [](J& j) { j["anatomical_frame"]["source"] = "xyz"; }, "anatomical_frame.source:", "is not"},
      {"text for a number", [](J& j) { j["segments"][0]["T_plan_init"][1][3] = "0"; }, "segments[0].T_plan_init[1][3]:", "expected a number"},
      {"2 numbers", [](J& j) { j["points_of_interest"][1]["planned_ct_mm"].erase(2); }, "points_of_interest[1].planned_ct_mm:", "3 numbers"},
      {"duplicate segment", [](J& j) { j["segments"][1]["name"] = "maxilla"; }, "segments[1].name:", "comes earlier"},
      {"duplicate point", [](J& j) { j["points_of_interest"][1]["name"] = "ANS"; }, "points_of_interest[1].name:", "comes earlier"},
      {"bad point name", [](J& j) { j["points_of_interest"][1]["name"] = "a,b"; }, "points_of_interest[1].name:", ""},
      {"unknown segment", [](J& j) { j["points_of_interest"][0]["segment"] = "mandible"; }, "points_of_interest[0].segment:", "no segment"},
      {"parent folder", [](J& j) { j["segments"][0]["mesh"] = "../other/maxilla.stl"; }, "segments[0].mesh:", "leaves the plan's folder"},
      {"hidden parent", [](J& j) { j["segments"][0]["mesh"] = "segments/../../x.stl"; }, "segments[0].mesh:", "leaves the plan's folder"},
      {"absolute", [](J& j) { j["segments"][0]["planned_mesh"] = "/etc/passwd"; }, "segments[0].planned_mesh:", "absolute"},
      {"empty path", [](J& j) { j["segments"][0]["mesh"] = ""; }, "segments[0].mesh:", "empty"},
      {"half a surface", [](J& j) { j["segments"][1]["mesh"] = "segments/skull.stl"; }, "segments[1].planned_mesh:", "null"},
      {"colour", [](J& j) { j["segments"][0]["color"][0] = 1.5; }, "segments[0].color:", "[0, 1]"},
      {"segments not a list", [](J& j) { j["segments"] = J::object(); }, "segments:", "expected an array"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.what);
    J j = base;
    c.edit(j);
    const std::string text = j.dump(2);
    const std::string msg = io_error_of([&] { og::plan::parse_navigation_plan(text, "plan.json"); });
    EXPECT_EQ(msg.rfind("plan.json: ", 0), 0u) << msg;
    EXPECT_TRUE(contains(msg, c.field)) << msg;
    EXPECT_TRUE(contains(msg, c.problem)) << msg;
  }
}

TEST(NavigationPlan, HandWrittenTextErrors) {
  std::string msg = io_error_of([] { og::plan::parse_navigation_plan("{\"format\": ", "p.json"); });
  EXPECT_TRUE(contains(msg, "p.json: not valid JSON")) << msg;
  msg = io_error_of([] { og::plan::parse_navigation_plan("[1, 2]", "p.json"); });
  EXPECT_TRUE(contains(msg, "p.json: expected a JSON object")) << msg;
  // nlohmann would keep the second "units" silently: the plan is rejected instead.
  std::string twice = kHandPlan;
  twice.replace(twice.find("\"units\": \"mm\","), 14, "\"units\": \"mm\", \"units\": \"mm\",");
  msg = io_error_of([&] { og::plan::parse_navigation_plan(twice, "p.json"); });
  EXPECT_TRUE(contains(msg, "p.json: units: appears twice")) << msg;
  // JSON has no infinity; an overflowing literal is one.
  std::string inf = kHandPlan;
  inf.replace(inf.find("[1, 2, 3]"), 9, "[1, 2, 1e999]");
  msg = io_error_of([&] { og::plan::parse_navigation_plan(inf, "p.json"); });
  EXPECT_TRUE(contains(msg, "p.json: not valid JSON")) << msg;
  EXPECT_TRUE(contains(msg, "1e999")) << msg;
}

TEST(NavigationPlan, ReadChecksTheMeshFilesExist) {
  Scratch dir;
  const Fixture f = make_case();
  og::plan::write_exports(f.r, dir.file("out"));
  fs::remove(dir.path() / "out" / "planned" / "mandible.stl");
  const std::string path = dir.file("out/navigation-plan.json");
  const std::string msg = io_error_of([&] { og::plan::read_navigation_plan(path); });
  EXPECT_EQ(msg.rfind(path + ": segments[1].planned_mesh: 'planned/mandible.stl'", 0), 0u) << msg;
  const std::string missing = dir.file("nope/navigation-plan.json");
  EXPECT_EQ(io_error_of([&] { og::plan::read_navigation_plan(missing); }).rfind(missing + ": ", 0), 0u);
}

// ---- what cannot be exported, and failed writes -----------------------------------------------------

TEST(PlanExport, CasesThatCannotBeExportedThrowBeforeWritingAnything) {
  Scratch dir;
  {
    Fixture f = make_case();
    f.r.segments[2].name = "mandible";  // two segments of one name
    EXPECT_THROW(og::plan::write_exports(f.r, dir.file("a")), og::ArgumentError);
  }
  {
    Fixture f = make_case();
    f.r.segments[0].name = "upper jaw";
    f.r.segments[1].name = "upper_jaw";  // one file name
    for (auto& l : std::vector<og::plan::Landmark>(f.r.landmarks.list())) f.r.landmarks.assign_segment(l.name, "");
    try {
      og::plan::write_exports(f.r, dir.file("a"));
      ADD_FAILURE() << "no throw";
    } catch (const og::ArgumentError& e) {
      EXPECT_TRUE(contains(e.what(), "'upper jaw' and 'upper_jaw'")) << e.what();
    }
  }
  {
    Fixture f = make_case();
    f.r.segments[1].T_plan_init.linear() *= 1.01;  // not rigid
    EXPECT_THROW(og::plan::write_exports(f.r, dir.file("a")), og::ArgumentError);
  }
  {
    Fixture f = make_case();
    f.r.landmarks.assign_segment("ANS", "zygoma");  // a segment the case does not have
    EXPECT_THROW(og::plan::write_exports(f.r, dir.file("a")), og::ArgumentError);
  }
  EXPECT_FALSE(fs::exists(dir.path() / "a"));
}

/// Every file under `dir` with its bytes.
std::map<std::string, std::string> snapshot(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = read_text(e.path().string());
  return out;
}

TEST(PlanExport, FailedWriteLeavesTheEarlierExportIntact) {
  Scratch dir;
  const Fixture f = make_case();
  const fs::path out = dir.path() / "out";
  og::plan::write_exports(f.r, out.string());
  const auto before = snapshot(out);

  // A second export of another plan fails half-way: a folder stands where the CSV goes.
  Fixture g = make_case();
  g.r.segments[0].T_plan_init = Eigen::Translation3d(0, 0, 9) * Eigen::Isometry3d::Identity();
  fs::remove(out / "landmark-movements.csv");
  fs::create_directory(out / "landmark-movements.csv");
  const std::string msg = io_error_of([&] { og::plan::write_exports(g.r, out.string()); });
  EXPECT_TRUE(contains(msg, "landmark-movements.csv")) << msg;
  fs::remove(out / "landmark-movements.csv");
  auto after = snapshot(out);
  // The plan navigation reads is still the first one (it is written last), whole.
  EXPECT_EQ(after["navigation-plan.json"], before.at("navigation-plan.json"));
  EXPECT_NO_THROW(og::plan::read_navigation_plan((out / "navigation-plan.json").string()));
  // Every file is whole: the old or the new version, no temporary files left.
  for (const auto& [name, bytes] : after) {
    EXPECT_EQ(name.find(".tmp-"), std::string::npos) << name;
    if (name.ends_with(".stl")) {
      EXPECT_NO_THROW(og::read_stl((out / name).string())) << name;
    }
  }
  EXPECT_EQ(after.size(), before.size() - 1);  // all but the CSV removed above

  // An output folder that cannot be created.
  write_text(dir.file("a-file"), "x");
  const std::string msg2 = io_error_of([&] { og::plan::write_exports(f.r, dir.file("a-file/out")); });
  EXPECT_EQ(msg2.rfind(dir.file("a-file/out") + ": ", 0), 0u) << msg2;
}

/// Runs write_exports into `out` as a user that cannot write there: in this process when not
/// root (after making the folder tree read-only), else in a child that became nobody (65534).
/// Returns "" when it threw an og::IoError naming the problem, "SKIP: ..." or what went wrong.
std::string export_without_permission(const CaseResult& r, const fs::path& out) {
  auto attempt = [&]() -> std::string {
    try {
      og::plan::write_exports(r, out.string());
      return "no exception";
    } catch (const og::IoError& e) {
      const std::string m = e.what();
      return contains(m, "Permission denied") ? "" : "unexpected message: " + m;
    } catch (const std::exception& e) {
      return std::string("wrong exception: ") + e.what();
    }
  };
  if (::geteuid() != 0) {
    for (const auto& e : fs::recursive_directory_iterator(out))
      if (e.is_directory()) fs::permissions(e.path(), fs::perms::owner_write, fs::perm_options::remove);
    fs::permissions(out, fs::perms::owner_write, fs::perm_options::remove);
    return attempt();
  }
  return og::test::run_as_nobody(attempt);
}

TEST(PlanExport, UnwritableFolderThrowsAndLeavesTheEarlierExport) {
  Scratch dir;
  const Fixture f = make_case();
  const fs::path out = dir.path() / "out";
  og::plan::write_exports(f.r, out.string());
  const auto before = snapshot(out);
  Fixture g = make_case();
  g.r.segments[1].T_plan_init = Eigen::Translation3d(4, 0, 0) * Eigen::Isometry3d::Identity();
  const std::string result = export_without_permission(g.r, out);
  if (result.rfind("SKIP: ", 0) == 0) GTEST_SKIP() << result;
  EXPECT_EQ(result, "");
  fs::permissions(out, fs::perms::owner_write, fs::perm_options::add);
  EXPECT_EQ(snapshot(out), before);
}

// ---- the engine's scene writer: argument checks -------------------------------------------------------

TEST(GltfScene, InconsistentScenesThrowArgumentError) {
  Scratch dir;
  const og::Mesh cube = og::make_box({0, 0, 0}, {1, 1, 1});
  auto base = [&] {
    og::GltfScene s;
    s.meshes.push_back({"cube", &cube, {1, 1, 1, 1}});
    og::GltfSceneNode n;
    n.name = "a";
    n.mesh = 0;
    s.nodes.push_back(n);
    return s;
  };
  EXPECT_NO_THROW(og::write_gltf_scene(base(), dir.file("ok.glb")));
  auto s = base();
  s.nodes[0].parent = 0;  // itself
  EXPECT_THROW(og::write_gltf_scene(s, dir.file("x.glb")), og::ArgumentError);
  s = base();
  s.nodes[0].mesh = 1;
  EXPECT_THROW(og::write_gltf_scene(s, dir.file("x.glb")), og::ArgumentError);
  s = base();
  s.nodes[0].rotation = Eigen::Quaterniond(2, 0, 0, 0);
  EXPECT_THROW(og::write_gltf_scene(s, dir.file("x.glb")), og::ArgumentError);
  s = base();
  s.animations.push_back({"anim", {0.0, 1.0}, {{0, {Eigen::Vector3d::Zero()}, {}}}});  // 1 key for 2 times
  EXPECT_THROW(og::write_gltf_scene(s, dir.file("x.glb")), og::ArgumentError);
  s = base();
  s.animations.push_back({"anim", {1.0, 1.0}, {}});  // times not increasing
  EXPECT_THROW(og::write_gltf_scene(s, dir.file("x.glb")), og::ArgumentError);
  s = base();
  s.meshes[0].mesh = nullptr;
  EXPECT_THROW(og::write_gltf_scene(s, dir.file("x.glb")), og::ArgumentError);
  EXPECT_FALSE(fs::exists(dir.file("x.glb")));
}

}  // namespace
