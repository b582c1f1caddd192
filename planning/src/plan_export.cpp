// Plan exports for navigation and other tools (see plan_export.h and docs/file-formats.md).
#include "planning/plan_export.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <initializer_list>
#include <map>
#include <set>
#include <system_error>
#include <nlohmann/json.hpp>

#include "engine/error.h"
#include "engine/file_io.h"
#include "engine/transform_json.h"
#include "engine/gltf_scene.h"
#include "engine/mesh_io.h"
#include "planning/landmarks.h"
#include "text_fields.h"

namespace og::plan {
namespace {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;

using text::cat;
using text::in_quotes;

/// Shortest text that reads back as exactly `v`.
std::string exact(double v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), r.ptr);
}

/// `v` with 6 decimals (1 nm), never "-0.000000".
std::string fixed6(double v) {
  if (std::abs(v) < 5e-7) v = 0;
  std::array<char, 64> buf{};
  std::snprintf(buf.data(), buf.size(), "%.6f", v);
  return buf.data();
}

/// The unit quaternion of a rotation, with w >= 0 (the short way from the identity).
Eigen::Quaterniond quaternion_of(const Eigen::Matrix3d& R) {
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return q;
}

// ---- the other files -----------------------------------------------------------------------------

/// ITK text transform file of `T` (LPS, mm) with `comment` lines after the header.
std::string itk_tfm(const Eigen::Isometry3d& T, const std::vector<std::string>& comment) {
  std::string out = "#Insight Transform File V1.0\n";
  for (const std::string& line : comment) out.append("# ").append(line).append("\n");
  out += "#Transform 0\nTransform: AffineTransform_double_3_3\nParameters:";
  const Eigen::Matrix4d m = T.matrix();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.append(" ").append(exact(m(r, c)));
  for (int r = 0; r < 3; ++r) out.append(" ").append(exact(m(r, 3)));
  out += "\nFixedParameters: 0 0 0\n";
  return out;
}

/// A CSV field, quoted when it holds a comma, quote or line break.
std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '"') q += '"';
    q += c;
  }
  q += '"';
  return q;
}

Mesh transformed(const Mesh& m, const Eigen::Isometry3d& T, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero()) {
  Mesh out;
  out.triangles = m.triangles;
  out.positions_mm.reserve(m.positions_mm.size());
  for (const Eigen::Vector3f& p : m.positions_mm) out.positions_mm.push_back((T * p.cast<double>() + offset).cast<float>());
  out.normals.reserve(m.normals.size());
  for (const Eigen::Vector3f& n : m.normals) out.normals.push_back((T.linear() * n.cast<double>()).cast<float>());
  return out;
}

bool has_surface(const CaseSegment& s) { return s.mesh && !s.mesh->empty(); }

void make_folder(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) throw IoError(dir.string(), cat({"cannot create the folder (", ec ? ec.message() : "a file is in the way", ")"}));
}

}  // namespace

std::string segment_file_name(const std::string& segment) {
  std::string s;
  for (char c : segment) s += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return s.empty() ? "segment" : s;
}

NavigationPlan navigation_plan_of(const CaseResult& r) {
  NavigationPlan plan;
  if (const std::string p = rigid_problem(r.frame.T_anat_ct.matrix()); !p.empty())
    throw ArgumentError(cat({"the case's anatomical frame T_anat_ct: ", p}));
  if (r.frame.source != "ct" && r.frame.source != "nhp")
    throw ArgumentError(cat({"the case's anatomical frame source ", in_quotes(r.frame.source), " is not 'ct' or 'nhp'"}));
  plan.frame = r.frame;
  std::map<std::string, std::string> file_names;  // file name -> segment
  for (const CaseSegment& s : r.segments) {
    if (s.name.empty()) throw ArgumentError("a segment has no name");
    for (const auto& other : plan.segments)
      if (other.name == s.name) throw ArgumentError(cat({"two segments are named ", in_quotes(s.name)}));
    const std::string file = segment_file_name(s.name);
    if (auto [it, fresh] = file_names.emplace(file, s.name); !fresh)
      throw ArgumentError(cat({"segments ", in_quotes(it->second), " and ", in_quotes(s.name), " would share the file name ", in_quotes(file)}));
    if (const std::string p = rigid_problem(s.T_plan_init.matrix()); !p.empty())
      throw ArgumentError(cat({"segment ", in_quotes(s.name), ": T_plan_init: ", p}));
    NavigationSegment ns;
    ns.name = s.name;
    if (has_surface(s)) {
      ns.mesh = cat({"segments/", file, ".stl"});
      ns.planned_mesh = cat({"planned/", file, ".stl"});
    }
    ns.color = s.color.cwiseMax(0.0f).cwiseMin(1.0f);
    ns.T_plan_init = s.T_plan_init;
    plan.segments.push_back(std::move(ns));
  }
  for (const Landmark& l : r.landmarks.list()) {
    PointOfInterest p;
    p.name = l.name;
    p.segment = l.segment;
    p.planned_ct_mm = l.p_ct_mm;
    const NavigationSegment* seg = nullptr;
    if (!l.segment.empty()) {
      seg = plan.find_segment(l.segment);
      if (!seg) throw ArgumentError(cat({"landmark ", in_quotes(l.name), " is on segment ", in_quotes(l.segment), ", which the case does not have"}));
    }
    if (const Landmark* init = r.initial_landmarks.find(l.name)) p.initial_ct_mm = init->p_ct_mm;
    else p.initial_ct_mm = seg ? Eigen::Vector3d(seg->T_plan_init.inverse() * l.p_ct_mm) : l.p_ct_mm;
    plan.points.push_back(std::move(p));
  }
  return plan;
}

void write_exports(const CaseResult& r, const std::string& out_dir, const ExportOptions& options) {
  // Everything that can be wrong with the case is found before the first file is written.
  const NavigationPlan plan = navigation_plan_of(r);
  const fs::path root(out_dir);
  make_folder(root);
  make_folder(root / "planned");
  make_folder(root / "transforms");
  if (options.initial_meshes) make_folder(root / "segments");

  // Meshes: initial (optional) and planned positions.
  for (size_t i = 0; i < r.segments.size(); ++i) {
    const CaseSegment& s = r.segments[i];
    if (!has_surface(s)) continue;
    if (options.initial_meshes) write_stl(*s.mesh, (root / plan.segments[i].mesh).string());
    write_stl(transformed(*s.mesh, s.T_plan_init), (root / plan.segments[i].planned_mesh).string());
  }

  // ITK transforms. ITK files hold the resampling transform (fixed -> moving, LPS); 3D Slicer takes
  // it as the node's "from parent" transform, so what moves a model under it is the inverse. To
  // move the initial segment to its planned position the file therefore holds T_plan_init^-1.
  for (const CaseSegment& s : r.segments) {
    const std::string file = segment_file_name(s.name);
    const Eigen::Isometry3d T_init_plan = s.T_plan_init.inverse();
    write_file_atomic((root / "transforms" / (file + ".tfm")).string(),
                      itk_tfm(T_init_plan, {cat({"OrthoGuide plan export, segment ", in_quotes(s.name), ". LPS, mm."}),
                                            "ITK convention (fixed -> moving): maps a planned-position point to its initial",
                                            "position, i.e. T_plan_init^-1. In 3D Slicer (which shows it as 'from parent'),",
                                            "applying it to the initial segment model moves the model to its planned position;",
                                            "in an ITK resampling it gives the image of the segment moved to its planned position."}));
    write_file_atomic((root / "transforms" / (file + ".inverse.tfm")).string(),
                      itk_tfm(s.T_plan_init, {cat({"OrthoGuide plan export, segment ", in_quotes(s.name), ". LPS, mm."}),
                                              cat({"The inverse of ", file, ".tfm: T_plan_init itself, which maps an initial-position"}),
                                              "point to its planned position. In 3D Slicer it moves the planned model back to the",
                                              "initial position."}));
  }

  // Landmark movements (the anatomical frame's axes for the deltas).
  {
    std::string csv = cat({"# OrthoGuide landmark movements: positions in the CT frame (DICOM patient LPS), mm; dx dy dz in the "
                           "anatomical frame (source ",
                           plan.frame.source, "): x toward the patient's right, y anterior, z superior\n"});
    csv += "name,segment,initial_x_mm,initial_y_mm,initial_z_mm,planned_x_mm,planned_y_mm,planned_z_mm,dx_mm,dy_mm,dz_mm,distance_mm\n";
    const Eigen::Matrix3d R_anat_ct = plan.frame.T_anat_ct.linear();
    for (const PointOfInterest& p : plan.points) {
      const Eigen::Vector3d d = R_anat_ct * (p.planned_ct_mm - p.initial_ct_mm);
      csv += csv_field(p.name);
      csv += ',';
      csv += csv_field(p.segment);
      for (const Eigen::Vector3d* v : {&p.initial_ct_mm, &p.planned_ct_mm, &d})
        for (int k = 0; k < 3; ++k) {
          csv += ',';
          csv += fixed6((*v)[k]);
        }
      csv += ',';
      csv += fixed6(d.norm());
      csv += '\n';
    }
    write_file_atomic((root / "landmark-movements.csv").string(), csv);
  }

  // The glTF scene. Root node: CT (LPS, mm) -> glTF (x = patient left, y = superior, z = anterior,
  // metres): a proper rotation (-90 deg about x) and a scale of 0.001. Each segment node pivots about
  // its mesh's bounding-box centre c (vertices are stored relative to c), so the animation turns the
  // segment about itself: its keyframes are (translation c, identity) and (T_plan_init * c, R).
  {
    GltfScene scene;
    scene.asset_extras = {{"units", "mm"},
                          {"frame", "vertex data and node translations are in the CT frame (DICOM patient LPS), mm"},
                          {"note", "the root node rotates LPS to glTF's y-up (x = patient left, y = superior, z = anterior) "
                                   "and scales mm to m; each segment node holds its planned position, the animation "
                                   "'initial-to-planned' goes from the initial position (t = 0 s) to the planned one (t = 2 s)"}};
    Eigen::Matrix3d M_gltf_ct;
    M_gltf_ct << 1, 0, 0, 0, 0, 1, 0, -1, 0;
    GltfSceneNode root_node;
    root_node.name = "orthoguide-case";
    root_node.rotation = quaternion_of(M_gltf_ct);
    root_node.scale = Eigen::Vector3d::Constant(0.001);
    scene.nodes.push_back(root_node);
    GltfAnimation anim;
    anim.name = "initial-to-planned";
    anim.times_s = {0.0, 2.0};
    std::vector<Mesh> local(r.segments.size());
    scene.meshes.reserve(r.segments.size());
    std::map<std::string, std::pair<int, Eigen::Vector3d>> seg_node;  // name -> node, pivot
    for (size_t i = 0; i < r.segments.size(); ++i) {
      const CaseSegment& s = r.segments[i];
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      GltfSceneNode n;
      n.name = s.name;
      n.parent = 0;
      if (has_surface(s)) {
        Eigen::Vector3f lo = s.mesh->positions_mm.front(), hi = lo;
        for (const Eigen::Vector3f& p : s.mesh->positions_mm) {
          lo = lo.cwiseMin(p);
          hi = hi.cwiseMax(p);
        }
        c = (0.5f * (lo + hi)).cast<double>();
        local[i] = transformed(*s.mesh, Eigen::Isometry3d::Identity(), -c);
        scene.meshes.push_back({s.name, &local[i], {s.color.x(), s.color.y(), s.color.z(), 1.0f}});
        n.mesh = static_cast<int>(scene.meshes.size() - 1);
      }
      const Eigen::Quaterniond q = quaternion_of(s.T_plan_init.linear());
      n.translation = s.T_plan_init * c;
      n.rotation = q;
      scene.nodes.push_back(n);
      const int node = static_cast<int>(scene.nodes.size() - 1);
      seg_node[s.name] = {node, c};
      anim.channels.push_back({node, {c, n.translation}, {Eigen::Quaterniond::Identity(), q}});
    }
    for (const PointOfInterest& p : plan.points) {
      GltfSceneNode n;
      n.name = cat({"landmark ", p.name});
      if (auto it = seg_node.find(p.segment); !p.segment.empty() && it != seg_node.end()) {
        n.parent = it->second.first;
        n.translation = p.initial_ct_mm - it->second.second;
      } else {
        n.parent = 0;
        n.translation = p.planned_ct_mm;
      }
      scene.nodes.push_back(n);
    }
    if (!anim.channels.empty()) scene.animations.push_back(std::move(anim));
    write_gltf_scene(scene, (root / "case.glb").string());
  }

  // Last: the plan names only files that now exist.
  write_file_atomic((root / "navigation-plan.json").string(), format_navigation_plan(plan));
}

}  // namespace og::plan
