// Landmarks: the standard set, the validated LandmarkSet, and the Slicer markups JSON and CSV formats.
#include "planning/landmarks.h"
#include "text_fields.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <system_error>

#include "engine/error.h"
#include "engine/file_io.h"

namespace og::plan {

using text::in_quotes;
using text::lower;
using text::parse_finite_double;
using text::split;
using text::trim;

namespace {

// ---- small text helpers ----------------------------------------------------------------------------


/// Shortest text that reads back as exactly `v`.
std::string format_double(double v) {
  std::array<char, 32> buf{};
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return std::string(buf.data(), r.ptr);
}

/// `v` with 3 significant digits, for messages.
std::string format_short(double v) {
  std::array<char, 32> buf{};
  std::snprintf(buf.data(), buf.size(), "%.3g", v);
  return buf.data();
}

std::string format_point(const Eigen::Vector3d& p) {
  return "(" + format_double(p.x()) + ", " + format_double(p.y()) + ", " + format_double(p.z()) + ")";
}

bool ends_with_nocase(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && lower(s.substr(s.size() - suffix.size())) == suffix;
}

void check_name(const std::string& name) {
  const std::string problem = landmark_name_problem(name);
  if (!problem.empty()) throw ArgumentError("landmark name " + in_quotes(name) + ": " + problem);
}

void check_segment(const std::string& landmark, const std::string& segment) {
  if (segment.empty()) return;
  const std::string problem = landmark_name_problem(segment);
  if (!problem.empty())
    throw ArgumentError("landmark " + in_quotes(landmark) + ": segment name " + in_quotes(segment) + ": " + problem);
}

}  // namespace

// ---- the standard set ------------------------------------------------------------------------------

const std::vector<StandardLandmark>& standard_landmarks() {
  static const std::vector<StandardLandmark> kStandard = {
      {"N", "Nasion: most anterior point of the frontonasal suture"},
      {"S", "Sella: centre of the sella turcica"},
      {"Or-L", "Orbitale left: lowest point of the left infraorbital margin"},
      {"Or-R", "Orbitale right: lowest point of the right infraorbital margin"},
      {"Po-L", "Porion left: highest point of the left external acoustic meatus"},
      {"Po-R", "Porion right: highest point of the right external acoustic meatus"},
      {"ANS", "Anterior nasal spine: tip of the anterior nasal spine"},
      {"PNS", "Posterior nasal spine: tip of the posterior nasal spine"},
      {"A", "A point (subspinale): deepest midline point of the maxillary concavity below ANS"},
      {"B", "B point (supramentale): deepest midline point of the mandibular concavity above Pog"},
      {"Pog", "Pogonion: most anterior point of the bony chin"},
      {"Me", "Menton: lowest point of the mandibular symphysis"},
      {"Gn", "Gnathion: midway between Pog and Me on the symphysis outline"},
      {"Go-L", "Gonion left: most inferior, posterior and lateral point of the left mandibular angle"},
      {"Go-R", "Gonion right: most inferior, posterior and lateral point of the right mandibular angle"},
      {"U1", "Upper incisor edge: incisal tip of the most prominent upper central incisor"},
      {"L1", "Lower incisor edge: incisal tip of the most prominent lower central incisor"},
      {"U6-L", "Upper first molar left: mesiobuccal cusp tip"},
      {"U6-R", "Upper first molar right: mesiobuccal cusp tip"},
      {"L6-L", "Lower first molar left: mesiobuccal cusp tip"},
      {"L6-R", "Lower first molar right: mesiobuccal cusp tip"},
      {"UDM", "Upper dental midline: between the upper central incisors at their incisal edges"},
      {"LDM", "Lower dental midline: between the lower central incisors at their incisal edges"},
  };
  return kStandard;
}

const StandardLandmark* find_standard_landmark(std::string_view name) {
  for (const StandardLandmark& s : standard_landmarks())
    if (s.name == name) return &s;
  return nullptr;
}

std::string landmark_name_problem(std::string_view name) {
  if (name.empty()) return "is empty";
  if (name.size() > kMaxLandmarkNameLength)
    return "is " + std::to_string(name.size()) + " bytes long (at most " + std::to_string(kMaxLandmarkNameLength) + ")";
  for (size_t i = 0; i < name.size(); ++i) {
    const auto u = static_cast<unsigned char>(name[i]);
    if (u < 0x20 || u >= 0x7f) {
      std::array<char, 8> hex{};
      std::snprintf(hex.data(), hex.size(), "0x%02x", unsigned(u));
      return "holds a control or non-ASCII byte (" + std::string(hex.data()) + " at position " + std::to_string(i + 1) +
             "); use printable ASCII";
    }
    if (name[i] == ',') return "holds a comma";
    if (name[i] == '"' || name[i] == '\'') return "holds a quote";
  }
  if (name.front() == ' ' || name.back() == ' ') return "starts or ends with a space";
  return "";
}

// ---- LandmarkSet -----------------------------------------------------------------------------------

std::vector<Landmark>::iterator LandmarkSet::find_or_throw(const std::string& name) {
  const auto it = std::find_if(landmarks_.begin(), landmarks_.end(), [&](const Landmark& l) { return l.name == name; });
  if (it == landmarks_.end()) throw ArgumentError("landmark " + in_quotes(name) + ": no such landmark");
  return it;
}

void LandmarkSet::check_position(const std::string& name, const Eigen::Vector3d& p_ct_mm, const Landmark* except) const {
  if (!p_ct_mm.allFinite())
    throw ArgumentError("landmark " + in_quotes(name) + ": position " + format_point(p_ct_mm) + " mm is not finite");
  for (const Landmark& l : landmarks_) {
    if (&l == except) continue;
    const double d_mm = (l.p_ct_mm - p_ct_mm).norm();
    if (d_mm <= kLandmarkDuplicateTolerance_mm)
      throw ArgumentError("landmark " + in_quotes(name) + ": position " + format_point(p_ct_mm) +
                          " mm duplicates landmark " + in_quotes(l.name) + " (" + format_short(d_mm) +
                          " mm apart; distinct landmarks must be more than " +
                          format_double(kLandmarkDuplicateTolerance_mm) + " mm apart)");
  }
}

void LandmarkSet::add(const std::string& name, const Eigen::Vector3d& p_ct_mm, const std::string& segment) {
  check_name(name);
  if (find(name) != nullptr) throw ArgumentError("landmark " + in_quotes(name) + ": already exists");
  check_segment(name, segment);
  check_position(name, p_ct_mm, nullptr);
  landmarks_.push_back(Landmark{name, p_ct_mm, segment});
}

void LandmarkSet::move(const std::string& name, const Eigen::Vector3d& p_ct_mm) {
  const auto it = find_or_throw(name);
  check_position(name, p_ct_mm, &*it);
  it->p_ct_mm = p_ct_mm;
}

void LandmarkSet::rename(const std::string& old_name, const std::string& new_name) {
  const auto it = find_or_throw(old_name);
  if (old_name == new_name) return;
  check_name(new_name);
  if (find(new_name) != nullptr)
    throw ArgumentError("landmark " + in_quotes(old_name) + ": cannot rename to " + in_quotes(new_name) +
                        ", which already exists");
  it->name = new_name;
}

void LandmarkSet::remove(const std::string& name) { landmarks_.erase(find_or_throw(name)); }

void LandmarkSet::assign_segment(const std::string& name, const std::string& segment) {
  const auto it = find_or_throw(name);
  check_segment(name, segment);
  it->segment = segment;
}

const Landmark* LandmarkSet::find(std::string_view name) const {
  for (const Landmark& l : landmarks_)
    if (l.name == name) return &l;
  return nullptr;
}

// ---- Slicer markups JSON ---------------------------------------------------------------------------

namespace {

using nlohmann::json;

/// Throws IoError(source, "<field>: <problem>").
[[noreturn]] void json_fail(const std::string& source, const std::string& field, const std::string& problem) {
  throw IoError(source, field + ": " + problem);
}

const char* json_type(const json& j) { return j.type_name(); }

/// Reads an optional string field; `fallback` when absent. Throws when present but not a string.
std::string optional_string(const json& obj, const char* key, const std::string& field, const std::string& source,
                            const std::string& fallback) {
  const auto it = obj.find(key);
  if (it == obj.end()) return fallback;
  if (!it->is_string()) json_fail(source, field + "." + key, std::string("expected a string, got ") + json_type(*it));
  return it->get<std::string>();
}

/// The factor from the markup's coordinateUnits to mm.
double units_to_mm(const json& markup, const std::string& field, const std::string& source) {
  const auto it = markup.find("coordinateUnits");
  if (it == markup.end()) return 1.0;
  const std::string f = field + ".coordinateUnits";
  std::string unit;
  if (it->is_string()) {
    unit = it->get<std::string>();
  } else if (it->is_array() && !it->empty() && (*it)[0].is_string()) {
    unit = (*it)[0].get<std::string>();  // a DICOM code triplet: ["mm", "UCUM", "millimeter"]
  } else {
    json_fail(source, f, std::string("expected a unit string or a code triplet, got ") + json_type(*it));
  }
  if (unit == "mm") return 1.0;
  if (unit == "um") return 1e-3;
  json_fail(source, f, in_quotes(unit) + " is not a supported unit (mm or um)");
}

void read_fiducial_markup(const json& markup, const std::string& field, const std::string& source, LandmarkSet& set) {
  const std::string system = optional_string(markup, "coordinateSystem", field, source, "LPS");
  if (system != "LPS" && system != "RAS")
    json_fail(source, field + ".coordinateSystem", in_quotes(system) + " is not LPS or RAS");
  // RAS -> LPS: x and y change sign; z is the same.
  const Eigen::Vector3d to_lps = system == "RAS" ? Eigen::Vector3d(-1.0, -1.0, 1.0) : Eigen::Vector3d(1.0, 1.0, 1.0);
  const double to_mm = units_to_mm(markup, field, source);

  const auto cps = markup.find("controlPoints");
  if (cps == markup.end()) json_fail(source, field + ".controlPoints", "missing");
  if (!cps->is_array())
    json_fail(source, field + ".controlPoints", std::string("expected an array, got ") + json_type(*cps));

  for (size_t i = 0; i < cps->size(); ++i) {
    const json& cp = (*cps)[i];
    const std::string cf = field + ".controlPoints[" + std::to_string(i) + "]";
    if (!cp.is_object()) json_fail(source, cf, std::string("expected an object, got ") + json_type(cp));

    const std::string status = optional_string(cp, "positionStatus", cf, source, "defined");
    if (status == "undefined") continue;  // a placeholder that was never placed
    if (status != "defined" && status != "preview")
      json_fail(source, cf + ".positionStatus", in_quotes(status) + " is not defined, preview or undefined");

    const auto label = cp.find("label");
    if (label == cp.end()) json_fail(source, cf + ".label", "missing");
    if (!label->is_string()) json_fail(source, cf + ".label", std::string("expected a string, got ") + json_type(*label));
    const std::string name = label->get<std::string>();
    const std::string name_problem = landmark_name_problem(name);
    if (!name_problem.empty()) json_fail(source, cf + ".label", in_quotes(name) + " " + name_problem);

    const auto pos = cp.find("position");
    if (pos == cp.end()) json_fail(source, cf + ".position", "missing");
    if (!pos->is_array() || pos->size() != 3)
      json_fail(source, cf + ".position",
                std::string("expected an array of 3 numbers, got ") +
                    (pos->is_array() ? "an array of " + std::to_string(pos->size()) : std::string(json_type(*pos))));
    Eigen::Vector3d p_ct_mm;
    for (int k = 0; k < 3; ++k) {
      const json& v = (*pos)[size_t(k)];
      if (!v.is_number())
        json_fail(source, cf + ".position[" + std::to_string(k) + "]",
                  std::string("expected a number, got ") + json_type(v));
      const double x = v.get<double>() * to_mm * to_lps[k];
      if (!std::isfinite(x)) json_fail(source, cf + ".position[" + std::to_string(k) + "]", "is not finite");
      p_ct_mm[k] = x;
    }

    const std::string segment = optional_string(cp, "orthoguideSegment", cf, source, "");
    if (!segment.empty()) {
      const std::string seg_problem = landmark_name_problem(segment);
      if (!seg_problem.empty()) json_fail(source, cf + ".orthoguideSegment", in_quotes(segment) + " " + seg_problem);
    }

    try {
      set.add(name, p_ct_mm, segment);
    } catch (const ArgumentError& e) {
      json_fail(source, cf, e.what());
    }
  }
}

}  // namespace

LandmarkSet parse_landmarks_markups_json(std::string_view text, const std::string& source_name) {
  json root;
  try {
    root = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {  // parse errors, and numbers beyond double's range (out_of_range.406)
    // e.what() reads "[json.exception.parse_error.101] parse error at line 3, column 1: ..."
    std::string msg = e.what();
    if (const size_t at = msg.find("] "); msg.rfind("[json.exception", 0) == 0 && at != std::string::npos)
      msg = msg.substr(at + 2);
    throw IoError(source_name, "not valid JSON: " + msg);
  }
  if (!root.is_object()) json_fail(source_name, "top level", std::string("expected an object, got ") + json_type(root));
  const auto markups = root.find("markups");
  if (markups == root.end()) json_fail(source_name, "markups", "missing (not a Slicer markups file)");
  if (!markups->is_array())
    json_fail(source_name, "markups", std::string("expected an array, got ") + json_type(*markups));

  LandmarkSet set;
  size_t fiducials = 0;
  for (size_t m = 0; m < markups->size(); ++m) {
    const json& markup = (*markups)[m];
    const std::string field = "markups[" + std::to_string(m) + "]";
    if (!markup.is_object()) json_fail(source_name, field, std::string("expected an object, got ") + json_type(markup));
    const auto type = markup.find("type");
    if (type == markup.end()) json_fail(source_name, field + ".type", "missing");
    if (!type->is_string())
      json_fail(source_name, field + ".type", std::string("expected a string, got ") + json_type(*type));
    if (type->get<std::string>() != "Fiducial") continue;  // lines, curves, planes: not landmarks
    ++fiducials;
    read_fiducial_markup(markup, field, source_name, set);
  }
  if (fiducials == 0) json_fail(source_name, "markups", "holds no markup of type Fiducial (a point list)");
  return set;
}

std::string format_landmarks_markups_json(const LandmarkSet& set) {
  using ojson = nlohmann::ordered_json;
  ojson points = ojson::array();
  size_t id = 0;
  for (const Landmark& l : set.list()) {
    const StandardLandmark* standard = find_standard_landmark(l.name);
    ojson cp;
    cp["id"] = std::to_string(++id);
    cp["label"] = l.name;
    cp["description"] = standard ? std::string(standard->description) : std::string();
    cp["associatedNodeID"] = "";
    cp["position"] = {l.p_ct_mm.x(), l.p_ct_mm.y(), l.p_ct_mm.z()};
    // Slicer writes an LPS file's identity orientation like this (its internal frame is RAS).
    cp["orientation"] = {-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0};
    cp["selected"] = true;
    cp["locked"] = false;
    cp["visibility"] = true;
    cp["positionStatus"] = "defined";
    if (!l.segment.empty()) cp["orthoguideSegment"] = l.segment;
    points.push_back(std::move(cp));
  }
  ojson markup;
  markup["type"] = "Fiducial";
  markup["coordinateSystem"] = "LPS";
  markup["coordinateUnits"] = "mm";
  markup["locked"] = false;
  markup["fixedNumberOfControlPoints"] = false;
  markup["labelFormat"] = "%N-%d";
  markup["lastUsedControlPointNumber"] = id;
  markup["controlPoints"] = std::move(points);
  markup["measurements"] = ojson::array();

  ojson root;
  root["@schema"] = std::string(kSlicerMarkupsSchema_v1_0_3);
  root["markups"] = ojson::array({std::move(markup)});
  return root.dump(4) + "\n";
}

LandmarkSet read_landmarks_markups_json(const std::string& path) {
  return parse_landmarks_markups_json(read_whole_file(path), path);
}

void write_landmarks_markups_json(const std::string& path, const LandmarkSet& set) {
  write_file_atomic(path, format_landmarks_markups_json(set));
}

// ---- CSV -------------------------------------------------------------------------------------------

LandmarkSet parse_landmarks_csv(std::string_view text, const std::string& source_name) {
  constexpr std::string_view kBom = "\xEF\xBB\xBF";
  if (text.substr(0, kBom.size()) == kBom) text.remove_prefix(kBom.size());

  static const std::array<const char*, 5> kColumns = {"name", "x", "y", "z", "segment"};
  static const std::array<const char*, 8> kBothColumns = {"name",         "segment",      "initial_x_mm", "initial_y_mm",
                                                          "initial_z_mm", "planned_x_mm", "planned_y_mm", "planned_z_mm"};
  LandmarkSet set;
  size_t columns = 0;  // 0 until the header is read; then 4 or 5
  size_t line_no = 0;
  for (std::string_view line : split(text, '\n')) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    const std::string_view content = trim(line);
    if (content.empty() || content.front() == '#') continue;
    const std::string at = "line " + std::to_string(line_no);
    std::vector<std::string_view> fields = split(content, ',');
    for (auto& f : fields) f = trim(f);

    if (columns == 0) {
      bool ok = fields.size() == 4 || fields.size() == 5;
      for (size_t i = 0; ok && i < fields.size(); ++i) ok = lower(fields[i]) == kColumns[i];
      bool both = fields.size() == kBothColumns.size();
      for (size_t i = 0; both && i < fields.size(); ++i) both = lower(fields[i]) == kBothColumns[i];
      if (!ok && !both)
        throw IoError(source_name, at + ": expected the header 'name,x,y,z' (or 'name,x,y,z,segment', or a planned case's "
                                       "'name,segment,initial_x_mm,...,planned_z_mm'), got " + in_quotes(content));
      columns = fields.size();
      continue;
    }
    if (columns == kBothColumns.size()) {
      // A planned case's landmarks.csv: the initial positions (where the CT has them) are read.
      if (fields.size() != columns)
        throw IoError(source_name, at + ": expected 8 fields (name,segment,initial x y z,planned x y z), got " +
                                       std::to_string(fields.size()));
      const std::string name(fields[0]), segment(fields[1]);
      if (const std::string problem = landmark_name_problem(name); !problem.empty())
        throw IoError(source_name, at + ", field name: " + in_quotes(name) + " " + problem);
      if (const std::string problem = landmark_name_problem(segment); !segment.empty() && !problem.empty())
        throw IoError(source_name, at + ", field segment: " + in_quotes(segment) + " " + problem);
      Eigen::Vector3d p[2];
      for (int k = 0; k < 6; ++k)
        if (!parse_finite_double(fields[size_t(k) + 2], p[k / 3][k % 3]))
          throw IoError(source_name, at + ", field " + kBothColumns[size_t(k) + 2] + ": " + in_quotes(fields[size_t(k) + 2]) +
                                         " is not a finite number");
      try {
        set.add(name, p[0], segment);
      } catch (const ArgumentError& e) {
        throw IoError(source_name, at + ": " + e.what());
      }
      continue;
    }

    if (fields.size() != columns)
      throw IoError(source_name, at + ": expected " + std::to_string(columns) + " fields (" +
                                     (columns == 4 ? "name,x,y,z" : "name,x,y,z,segment") + "), got " +
                                     std::to_string(fields.size()));
    const std::string name(fields[0]);
    if (const std::string problem = landmark_name_problem(name); !problem.empty())
      throw IoError(source_name, at + ", field name: " + in_quotes(name) + " " + problem);
    Eigen::Vector3d p_ct_mm;
    for (int k = 0; k < 3; ++k) {
      const std::string_view tok = fields[size_t(k) + 1];
      if (!parse_finite_double(tok, p_ct_mm[k]))
        throw IoError(source_name, at + ", field " + kColumns[size_t(k) + 1] + ": " + in_quotes(tok) +
                                       " is not a finite number");
    }
    std::string segment;
    if (columns == 5) {
      segment = std::string(fields[4]);
      if (const std::string problem = landmark_name_problem(segment); !segment.empty() && !problem.empty())
        throw IoError(source_name, at + ", field segment: " + in_quotes(segment) + " " + problem);
    }
    try {
      set.add(name, p_ct_mm, segment);
    } catch (const ArgumentError& e) {
      throw IoError(source_name, at + ": " + e.what());
    }
  }
  if (columns == 0) throw IoError(source_name, "no header line 'name,x,y,z' (the file holds no data)");
  return set;
}

std::string format_landmarks_csv(const LandmarkSet& set) {
  const bool with_segment =
      std::any_of(set.list().begin(), set.list().end(), [](const Landmark& l) { return !l.segment.empty(); });
  std::string out = "# OrthoGuide landmarks: CT frame (DICOM patient LPS), mm\n";
  out += with_segment ? "name,x,y,z,segment\n" : "name,x,y,z\n";
  for (const Landmark& l : set.list()) {
    out += l.name;
    // Appended piecewise: `"," + std::string&&` trips GCC 12's -Wrestrict false positive at -O3.
    for (int k = 0; k < 3; ++k) {
      out += ',';
      out += format_double(l.p_ct_mm[k]);
    }
    if (with_segment) {
      out += ',';
      out += l.segment;
    }
    out += '\n';
  }
  return out;
}

std::string format_landmarks_csv_initial_planned(const LandmarkSet& initial, const LandmarkSet& planned) {
  std::string out = "# OrthoGuide landmarks of a planned case: CT frame (DICOM patient LPS), mm; initial = where the CT has "
                    "them, planned = after the plan's moves\n";
  out += "name,segment,initial_x_mm,initial_y_mm,initial_z_mm,planned_x_mm,planned_y_mm,planned_z_mm\n";
  for (const Landmark& l : initial.list()) {
    const Landmark* moved = planned.find(l.name);
    out += l.name;
    out += ',';
    out += moved ? moved->segment : l.segment;
    for (const Eigen::Vector3d& p : {l.p_ct_mm, moved ? moved->p_ct_mm : l.p_ct_mm})
      for (int k = 0; k < 3; ++k) {
        out += ',';
        out += format_double(p[k]);
      }
    out += '\n';
  }
  return out;
}

LandmarkSet read_landmarks_csv(const std::string& path) { return parse_landmarks_csv(read_whole_file(path), path); }

void write_landmarks_csv(const std::string& path, const LandmarkSet& set) {
  write_file_atomic(path, format_landmarks_csv(set));
}

// ---- by file name ----------------------------------------------------------------------------------

LandmarkSet read_landmarks(const std::string& path) {
  if (ends_with_nocase(path, ".json")) return read_landmarks_markups_json(path);
  if (ends_with_nocase(path, ".csv")) return read_landmarks_csv(path);
  throw IoError(path, "unknown landmark file type (expected .mrk.json or .csv)");
}

void write_landmarks(const std::string& path, const LandmarkSet& set) {
  if (ends_with_nocase(path, ".json")) return write_landmarks_markups_json(path, set);
  if (ends_with_nocase(path, ".csv")) return write_landmarks_csv(path, set);
  throw IoError(path, "unknown landmark file type (expected .mrk.json or .csv)");
}

}  // namespace og::plan
