// The navigation plan: its JSON, written and read strictly (planning/navigation_plan.h).
#include "planning/navigation_plan.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <set>
#include <system_error>

#include "engine/error.h"
#include "engine/file_io.h"
#include "engine/transform_json.h"
#include "planning/landmarks.h"
#include "text_fields.h"

namespace og::plan {
namespace {

namespace fs = std::filesystem;
using ojson = nlohmann::ordered_json;

constexpr const char* kFrameName = "CT (DICOM patient LPS)";

using text::cat;
using text::in_quotes;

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

}  // namespace

std::string NavigationPlan::file(const std::string& relative) const {
  return folder.empty() ? relative : (fs::path(folder) / relative).string();
}

const NavigationSegment* NavigationPlan::find_segment(const std::string& name) const {
  for (const auto& s : segments)
    if (s.name == name) return &s;
  return nullptr;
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

}  // namespace og::plan
