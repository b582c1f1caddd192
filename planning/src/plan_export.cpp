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

namespace og::plan {
namespace {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;

constexpr const char* kFrameName = "CT (DICOM patient LPS)";

/// The pieces joined (avoids GCC 12's false -Wrestrict on "literal" + std::string&&).
std::string cat(std::initializer_list<std::string_view> parts) {
  std::string out;
  for (std::string_view p : parts) out.append(p);
  return out;
}

std::string in_quotes(std::string_view s) { return cat({"'", s, "'"}); }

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

// ---- JSON ----------------------------------------------------------------------------------------

/// JSON text with 2-space indents, where an array of scalars (a vector, a matrix row) stays on one line.
void pretty(const ojson& j, int indent, std::string& out) {
  const auto scalar = [](const ojson& v) { return !v.is_structured(); };
  if (j.is_array() && std::all_of(j.begin(), j.end(), scalar)) {
    out += '[';
    for (size_t i = 0; i < j.size(); ++i) out.append(i ? ", " : "").append(j[i].dump());
    out += ']';
    return;
  }
  if (!j.is_structured() || j.empty()) {
    out += j.dump();
    return;
  }
  const std::string pad(size_t(indent + 2), ' ');
  out += j.is_array() ? "[\n" : "{\n";
  size_t i = 0;
  for (auto it = j.begin(); it != j.end(); ++it, ++i) {
    out.append(i ? ",\n" : "").append(pad);
    if (j.is_object()) out.append(ojson(it.key()).dump()).append(": ");
    pretty(*it, indent + 2, out);
  }
  out.append("\n").append(size_t(indent), ' ').append(j.is_array() ? "]" : "}");
}

/// The double nearest the shortest decimal that reads back as `f` (0.93f gives 0.93, not 0.930000007).
double float_as_decimal(float f) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), f);
  double d = 0;
  std::from_chars(buf.data(), r.ptr, d);
  return d;
}

ojson vec_json(const Eigen::Vector3d& v) { return ojson::array({v.x(), v.y(), v.z()}); }

/// Strict reading of the plan's JSON: every problem names the field.
class PlanParser {
 public:
  explicit PlanParser(const std::string& source) : src_(source) {}

  [[noreturn]] void fail(const std::string& field, const std::string& problem) const {
    throw IoError(src_, field.empty() ? problem : cat({field, ": ", problem}));
  }

  static std::string sub(const std::string& parent, std::string_view key) {
    return parent.empty() ? std::string(key) : cat({parent, ".", key});
  }
  static std::string at(const std::string& parent, size_t i) { return cat({parent, "[", std::to_string(i), "]"}); }

  /// `obj` must be an object with exactly `keys` (all required).
  void exact_keys(const ojson& obj, const std::string& path, std::initializer_list<const char*> keys) const {
    if (!obj.is_object()) fail(path.empty() ? "the file" : path, "expected an object");
    for (const char* k : keys)
      if (!obj.contains(k)) fail(sub(path, k), "missing");
    for (const auto& item : obj.items())
      if (std::find_if(keys.begin(), keys.end(), [&](const char* k) { return item.key() == k; }) == keys.end())
        fail(sub(path, item.key()), "unknown field");
  }

  std::string string(const ojson& v, const std::string& path) const {
    if (!v.is_string()) fail(path, "expected a string");
    return v.get<std::string>();
  }

  double number(const ojson& v, const std::string& path) const {
    if (!v.is_number()) fail(path, "expected a number");
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail(path, "not a finite number");
    return x;
  }

  Eigen::Vector3d vec3(const ojson& v, const std::string& path) const {
    if (!v.is_array() || v.size() != 3) fail(path, "expected 3 numbers");
    return {number(v[0], at(path, 0)), number(v[1], at(path, 1)), number(v[2], at(path, 2))};
  }

  Eigen::Isometry3d rigid(const ojson& v, const std::string& path) const {
    try {
      return rigid_from_json(v);
    } catch (const TransformJsonError& e) {
      fail(std::string(path).append(e.where()), e.problem());
    }
  }

  /// A mesh path: relative, '/'-separated, inside the plan's folder; null gives "".
  std::string mesh_path(const ojson& v, const std::string& path) const {
    if (v.is_null()) return "";
    const std::string s = string(v, path);
    if (s.empty()) fail(path, "empty (null means no surface)");
    for (char c : s)
      if (static_cast<unsigned char>(c) < 0x20 || c == '\\' || c == ':') fail(path, cat({in_quotes(s), " has a character not allowed in a plan path"}));
    if (s.front() == '/') fail(path, cat({in_quotes(s), " is absolute (paths are relative to the plan's folder)"}));
    size_t start = 0;
    while (start <= s.size()) {
      const size_t end = std::min(s.find('/', start), s.size());
      const std::string_view part(s.data() + start, end - start);
      if (part == "..") fail(path, cat({in_quotes(s), " leaves the plan's folder"}));
      if (part.empty() || part == ".") fail(path, cat({in_quotes(s), " is not a plain relative path"}));
      start = end + 1;
    }
    return s;
  }

  NavigationPlan parse(std::string_view text) const {
    ojson j;
    try {
      j = parse_rejecting_duplicate_keys(text);
    } catch (const ojson::exception& e) {  // parse errors, and numbers beyond double's range
      fail("", cat({"not valid JSON (", e.what(), ")"}));
    }
    if (!j.is_object()) fail("", "expected a JSON object");
    // Format and version first, so that another file or version says so rather than "unknown field".
    if (!j.contains("format")) fail("format", "missing");
    if (string(j["format"], "format") != kNavigationPlanFormat)
      fail("format", cat({in_quotes(j["format"].get<std::string>()), " is not ", in_quotes(kNavigationPlanFormat)}));
    if (!j.contains("schema_version")) fail("schema_version", "missing");
    if (!j["schema_version"].is_number_integer() || j["schema_version"].get<int64_t>() != kNavigationPlanSchemaVersion)
      fail("schema_version", cat({j["schema_version"].dump(), " is not a version this program reads (",
                                  std::to_string(kNavigationPlanSchemaVersion), ")"}));
    exact_keys(j, "", {"format", "schema_version", "units", "frame", "anatomical_frame", "segments", "points_of_interest"});
    if (string(j["units"], "units") != "mm") fail("units", cat({in_quotes(j["units"].get<std::string>()), " is not 'mm'"}));
    if (string(j["frame"], "frame") != kFrameName)
      fail("frame", cat({in_quotes(j["frame"].get<std::string>()), " is not ", in_quotes(kFrameName)}));

    NavigationPlan plan;
    const ojson& af = j["anatomical_frame"];
    exact_keys(af, "anatomical_frame", {"source", "T_anat_ct"});
    plan.frame.source = string(af["source"], "anatomical_frame.source");
    if (plan.frame.source != "ct" && plan.frame.source != "nhp")
      fail("anatomical_frame.source", cat({in_quotes(plan.frame.source), " is not 'ct' or 'nhp'"}));
    plan.frame.T_anat_ct = rigid(af["T_anat_ct"], "anatomical_frame.T_anat_ct");

    const ojson& segs = j["segments"];
    if (!segs.is_array()) fail("segments", "expected an array");
    std::set<std::string> seg_names;
    for (size_t i = 0; i < segs.size(); ++i) {
      const std::string p = at("segments", i);
      exact_keys(segs[i], p, {"name", "mesh", "planned_mesh", "color", "T_ct_initial", "T_plan_init"});
      NavigationSegment s;
      s.name = string(segs[i]["name"], sub(p, "name"));
      if (s.name.empty()) fail(sub(p, "name"), "empty");
      for (char c : s.name)
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) fail(sub(p, "name"), "has a control character");
      if (!seg_names.insert(s.name).second) fail(sub(p, "name"), cat({"a segment named ", in_quotes(s.name), " comes earlier"}));
      s.mesh = mesh_path(segs[i]["mesh"], sub(p, "mesh"));
      s.planned_mesh = mesh_path(segs[i]["planned_mesh"], sub(p, "planned_mesh"));
      if (s.mesh.empty() != s.planned_mesh.empty()) fail(sub(p, "planned_mesh"), "must be null exactly when mesh is");
      const Eigen::Vector3d c = vec3(segs[i]["color"], sub(p, "color"));
      if ((c.array() < 0).any() || (c.array() > 1).any()) fail(sub(p, "color"), "components must be in [0, 1]");
      s.color = c.cast<float>();
      s.T_ct_initial = rigid(segs[i]["T_ct_initial"], sub(p, "T_ct_initial"));
      s.T_plan_init = rigid(segs[i]["T_plan_init"], sub(p, "T_plan_init"));
      plan.segments.push_back(std::move(s));
    }

    const ojson& pts = j["points_of_interest"];
    if (!pts.is_array()) fail("points_of_interest", "expected an array");
    std::set<std::string> point_names;
    for (size_t i = 0; i < pts.size(); ++i) {
      const std::string p = at("points_of_interest", i);
      exact_keys(pts[i], p, {"name", "segment", "initial_ct_mm", "planned_ct_mm"});
      PointOfInterest poi;
      poi.name = string(pts[i]["name"], sub(p, "name"));
      if (const std::string problem = landmark_name_problem(poi.name); !problem.empty())
        fail(sub(p, "name"), cat({in_quotes(poi.name), " ", problem}));
      if (!point_names.insert(poi.name).second) fail(sub(p, "name"), cat({"a point named ", in_quotes(poi.name), " comes earlier"}));
      poi.segment = string(pts[i]["segment"], sub(p, "segment"));
      if (!poi.segment.empty() && !seg_names.count(poi.segment))
        fail(sub(p, "segment"), cat({"no segment named ", in_quotes(poi.segment)}));
      poi.initial_ct_mm = vec3(pts[i]["initial_ct_mm"], sub(p, "initial_ct_mm"));
      poi.planned_ct_mm = vec3(pts[i]["planned_ct_mm"], sub(p, "planned_ct_mm"));
      plan.points.push_back(std::move(poi));
    }
    return plan;
  }

 private:
  // nlohmann keeps the last of two equal keys silently; a plan with one is rejected instead.
  ojson parse_rejecting_duplicate_keys(std::string_view text) const {
    std::vector<std::set<std::string>> open;
    std::string duplicate;
    auto cb = [&](int, ojson::parse_event_t ev, ojson& parsed) {
      if (ev == ojson::parse_event_t::object_start) open.emplace_back();
      else if (ev == ojson::parse_event_t::object_end) {
        if (!open.empty()) open.pop_back();
      } else if (ev == ojson::parse_event_t::key && !open.empty()) {
        const std::string k = parsed.get<std::string>();
        if (!open.back().insert(k).second && duplicate.empty()) duplicate = k;
      }
      return true;
    };
    ojson j = ojson::parse(text.begin(), text.end(), cb);
    if (!duplicate.empty()) fail(duplicate, "appears twice in one object");
    return j;
  }

  const std::string& src_;
};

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

std::string NavigationPlan::file(const std::string& relative) const {
  return folder.empty() ? relative : (fs::path(folder) / relative).string();
}

const NavigationSegment* NavigationPlan::find_segment(const std::string& name) const {
  for (const auto& s : segments)
    if (s.name == name) return &s;
  return nullptr;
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

std::string format_navigation_plan(const NavigationPlan& plan) {
  ojson j;
  j["format"] = kNavigationPlanFormat;
  j["schema_version"] = kNavigationPlanSchemaVersion;
  j["units"] = "mm";
  j["frame"] = kFrameName;
  j["anatomical_frame"] = {{"source", plan.frame.source}, {"T_anat_ct", rigid_to_json<ojson>(plan.frame.T_anat_ct)}};
  j["segments"] = ojson::array();
  for (const NavigationSegment& s : plan.segments) {
    ojson js;
    js["name"] = s.name;
    js["mesh"] = s.mesh.empty() ? ojson(nullptr) : ojson(s.mesh);
    js["planned_mesh"] = s.planned_mesh.empty() ? ojson(nullptr) : ojson(s.planned_mesh);
    js["color"] = ojson::array({float_as_decimal(s.color.x()), float_as_decimal(s.color.y()), float_as_decimal(s.color.z())});
    js["T_ct_initial"] = rigid_to_json<ojson>(s.T_ct_initial);
    js["T_plan_init"] = rigid_to_json<ojson>(s.T_plan_init);
    j["segments"].push_back(std::move(js));
  }
  j["points_of_interest"] = ojson::array();
  for (const PointOfInterest& p : plan.points) {
    ojson jp;
    jp["name"] = p.name;
    jp["segment"] = p.segment;
    jp["initial_ct_mm"] = vec_json(p.initial_ct_mm);
    jp["planned_ct_mm"] = vec_json(p.planned_ct_mm);
    j["points_of_interest"].push_back(std::move(jp));
  }
  std::string out;
  pretty(j, 0, out);
  out += '\n';
  return out;
}

NavigationPlan parse_navigation_plan(std::string_view text, const std::string& source_name) {
  return PlanParser(source_name).parse(text);
}

NavigationPlan read_navigation_plan(const std::string& path) {
  NavigationPlan plan = parse_navigation_plan(read_whole_file(path), path);
  const fs::path dir = fs::path(path).parent_path();
  plan.folder = dir.empty() ? std::string(".") : dir.string();
  for (size_t i = 0; i < plan.segments.size(); ++i) {
    const NavigationSegment& s = plan.segments[i];
    for (const auto& [field, rel] : {std::pair<const char*, const std::string&>{"mesh", s.mesh}, {"planned_mesh", s.planned_mesh}}) {
      std::error_code ec;
      if (!rel.empty() && !fs::is_regular_file(plan.file(rel), ec))
        throw IoError(path, cat({"segments[", std::to_string(i), "].", field, ": ", in_quotes(rel), " is not a file in the plan's folder"}));
    }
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
