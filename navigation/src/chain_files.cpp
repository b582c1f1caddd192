// The guidance workflow's files, one reader and one writer each (navigation/chain_files.h).
#include "navigation/chain_files.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>

#include "engine/error.h"
#include "engine/file_io.h"
#include "engine/transform_json.h"

namespace og::nav {
namespace {

using nlohmann::json;

json parse_json(const std::string& text, const std::string& source) {
  try {
    return json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for a number too large
    throw IoError(source, std::string("not JSON (").append(e.what()).append(")"));
  }
}

// A rigid 4x4 from JSON rows (engine/transform_json.h); IoError(source, "<key>...: <problem>") otherwise.
Eigen::Isometry3d rigid_of(const json& v, const std::string& source, const std::string& key) {
  try {
    return rigid_from_json(v);
  } catch (const TransformJsonError& e) {
    throw IoError(source, std::string(key).append(e.where()).append(": ").append(e.problem()));
  }
}

json rows_of(const Eigen::Isometry3d& T, const char* key) {
  try {
    return rigid_to_json(T);
  } catch (const ArgumentError&) {
    throw ArgumentError(std::string(key).append(": not finite"));
  }
}

}  // namespace

RegistrationResult parse_registration_result(const std::string& text, const std::string& source_name) {
  const json j = parse_json(text, source_name);
  if (!j.is_object()) throw IoError(source_name, "expected a JSON object");
  if (j.contains("format") && (!j["format"].is_string() || j["format"].get<std::string>() != kRegistrationResultFormat))
    throw IoError(source_name, std::string("format: expected \"").append(kRegistrationResultFormat).append("\""));
  if (j.contains("version") && (!j["version"].is_number_integer() || j["version"].get<long long>() != 1))
    throw IoError(source_name, "version: expected 1");
  RegistrationResult r;
  if (j.contains("T_ct_tracker")) r.T_ct_tracker = rigid_of(j["T_ct_tracker"], source_name, "T_ct_tracker");
  if (j.contains("T_ct_maxR")) r.T_ct_maxR = rigid_of(j["T_ct_maxR"], source_name, "T_ct_maxR");
  if (r.T_ct_tracker && r.T_ct_maxR) throw IoError(source_name, "T_ct_tracker, T_ct_maxR: both given; expected exactly one");
  if (!r.T_ct_tracker && !r.T_ct_maxR)
    throw IoError(source_name, "T_ct_tracker / T_ct_maxR: missing (expected exactly one, 4 rows of 4 numbers)");
  if (j.contains("marker_tool")) {
    if (!j["marker_tool"].is_string()) throw IoError(source_name, "marker_tool: expected a string");
    r.marker_tool = j["marker_tool"].get<std::string>();
  }
  if (j.contains("fre_rms_mm")) {
    const json& f = j["fre_rms_mm"];
    if (!f.is_number() || !std::isfinite(f.get<double>()) || f.get<double>() < 0)
      throw IoError(source_name, "fre_rms_mm: expected a finite number >= 0");
    r.fre_rms_mm = f.get<double>();
  }
  if (j.contains("residuals")) {
    const json& rs = j["residuals"];
    if (!rs.is_array()) throw IoError(source_name, "residuals: expected an array");
    for (std::size_t i = 0; i < rs.size(); ++i) {
      const std::string where = std::string("residuals[").append(std::to_string(i)).append("]");
      const json& e = rs[i];
      if (!e.is_object()) throw IoError(source_name, where + ": expected an object");
      if (!e.contains("name") || !e["name"].is_string() || e["name"].get<std::string>().empty())
        throw IoError(source_name, where + ".name: expected a non-empty string");
      if (!e.contains("residual_mm") || !e["residual_mm"].is_number() || !std::isfinite(e["residual_mm"].get<double>()) ||
          e["residual_mm"].get<double>() < 0)
        throw IoError(source_name, where + ".residual_mm: expected a finite number >= 0");
      RegistrationResidual res{e["name"].get<std::string>(), e["residual_mm"].get<double>(), true};
      if (e.contains("used")) {
        if (!e["used"].is_boolean()) throw IoError(source_name, where + ".used: expected true or false");
        res.used = e["used"].get<bool>();
      }
      r.residuals.push_back(std::move(res));
    }
  }
  return r;
}

RegistrationResult read_registration_result(const std::string& path) {
  return parse_registration_result(read_whole_file(path), path);
}

ChainCalibration parse_chain_calibration(const std::string& text, const std::string& source_name) {
  const json j = parse_json(text, source_name);
  if (!j.is_object()) throw IoError(source_name, "expected a JSON object");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (it.key() != "format" && it.key() != "version" && it.key() != "T_ct_maxR" && it.key() != "T_maxR_head" &&
        it.key() != "T_head_maxPi")
      throw IoError(source_name, std::string(it.key()).append(": unknown key"));
  if (!j.contains("format") || !j["format"].is_string() || j["format"].get<std::string>() != kChainCalibrationFormat)
    throw IoError(source_name, std::string("format: expected \"").append(kChainCalibrationFormat).append("\""));
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<long long>() != kChainCalibrationVersion)
    throw IoError(source_name, "version: expected 1");
  for (const char* key : {"T_ct_maxR", "T_maxR_head", "T_head_maxPi"})
    if (!j.contains(key)) throw IoError(source_name, std::string(key).append(": missing"));
  ChainCalibration c;
  c.T_ct_maxR = rigid_of(j["T_ct_maxR"], source_name, "T_ct_maxR");
  c.T_maxR_head = rigid_of(j["T_maxR_head"], source_name, "T_maxR_head");
  c.T_head_maxPi = rigid_of(j["T_head_maxPi"], source_name, "T_head_maxPi");
  return c;
}

ChainCalibration read_chain_calibration(const std::string& path) {
  return parse_chain_calibration(read_whole_file(path), path);
}

std::string format_chain_calibration(const ChainCalibration& c) {
  json j;
  j["format"] = std::string(kChainCalibrationFormat);
  j["version"] = kChainCalibrationVersion;
  j["T_ct_maxR"] = rows_of(c.T_ct_maxR, "T_ct_maxR");
  j["T_maxR_head"] = rows_of(c.T_maxR_head, "T_maxR_head");
  j["T_head_maxPi"] = rows_of(c.T_head_maxPi, "T_head_maxPi");
  return j.dump(2).append("\n");
}

void write_chain_calibration(const std::string& path, const ChainCalibration& c) {
  write_file_atomic(path, format_chain_calibration(c));
}

ProbeTip parse_probe_tip(const std::string& text, const std::string& source_name) {
  const json j = parse_json(text, source_name);
  if (!j.is_object()) throw IoError(source_name, "expected a JSON object");
  if (!j.contains("format") || !j["format"].is_string() || j["format"].get<std::string>() != "orthoguide-pivot")
    throw IoError(source_name, "format: expected \"orthoguide-pivot\" (write it with orthoguide pivot --out)");
  if (!j.contains("version") || !j["version"].is_number_integer() || j["version"].get<long long>() != 1)
    throw IoError(source_name, "version: expected 1");
  if (!j.contains("tool") || !j["tool"].is_string() || j["tool"].get<std::string>().empty())
    throw IoError(source_name, "tool: expected a non-empty string");
  ProbeTip t;
  t.tool = j["tool"].get<std::string>();
  const std::string expected = "tip_probe_mm: expected an array of 3 finite numbers";
  if (!j.contains("tip_probe_mm") || !j["tip_probe_mm"].is_array() || j["tip_probe_mm"].size() != 3)
    throw IoError(source_name, expected);
  for (std::size_t k = 0; k < 3; ++k) {
    const json& v = j["tip_probe_mm"][k];
    if (!v.is_number() || !std::isfinite(v.get<double>())) throw IoError(source_name, expected);
    t.tip_probe_mm[static_cast<int>(k)] = v.get<double>();
  }
  return t;
}

ProbeTip read_probe_tip(const std::string& path) { return parse_probe_tip(read_whole_file(path), path); }

ProbeTip read_probe_tip_for(const std::string& path, const std::string& tool) {
  ProbeTip t = read_probe_tip(path);
  if (t.tool != tool)
    throw IoError(path, std::string("tool: the tip was calibrated for '").append(t.tool).append("', not for '").append(tool).append("'"));
  return t;
}

namespace {
json vec_json(const Eigen::Vector3d& v, const char* key) {
  if (!v.allFinite()) throw ArgumentError(std::string(key).append(": not finite"));
  return json::array({v.x(), v.y(), v.z()});
}
}  // namespace

std::string format_probe_tip(const std::string& tool, const PivotResult& pivot, std::size_t poses, const std::string& recording) {
  if (tool.empty()) throw ArgumentError("format_probe_tip: empty tool name");
  double worst = 0.0;
  for (double d : pivot.residual_mm) worst = std::max(worst, d);
  if (!std::isfinite(pivot.rms_mm) || !std::isfinite(worst)) throw ArgumentError("format_probe_tip: residuals not finite");
  json j;
  j["format"] = "orthoguide-pivot";
  j["version"] = 1;
  j["recording"] = recording;
  j["tool"] = tool;
  j["poses"] = poses;
  j["tip_probe_mm"] = vec_json(pivot.tip_probe_mm, "tip_probe_mm");
  j["pivot_tracker_mm"] = vec_json(pivot.pivot_tracker_mm, "pivot_tracker_mm");
  j["rms_mm"] = pivot.rms_mm;
  j["max_residual_mm"] = worst;
  return j.dump(2).append("\n");
}

void write_probe_tip(const std::string& path, const std::string& tool, const PivotResult& pivot, std::size_t poses,
                     const std::string& recording) {
  write_file_atomic(path, format_probe_tip(tool, pivot, poses, recording));
}

RegistrationResult registration_result_of(const NamedRegistration& reg, bool marker_frame, const std::string& marker_tool) {
  RegistrationResult r;
  if (marker_frame) {
    r.T_ct_maxR = reg.fit.T_ct_tracker;
    r.marker_tool = marker_tool;
  } else {
    r.T_ct_tracker = reg.fit.T_ct_tracker;
  }
  r.fre_rms_mm = reg.fit.fre_rms_mm;
  r.fle_rms_mm_estimate = reg.fle_rms_mm;
  r.excluded = reg.excluded;
  r.worst = reg.names.at(reg.fit.worst_index);
  for (std::size_t i = 0; i < reg.names.size(); ++i)
    r.residuals.push_back({reg.names[i], reg.fit.residual_mm[i], reg.names[i] != reg.excluded});
  return r;
}

std::string format_registration_result(const RegistrationResult& r) {
  if (r.T_ct_tracker.has_value() == r.T_ct_maxR.has_value())
    throw ArgumentError("format_registration_result: exactly one of T_ct_tracker and T_ct_maxR must be set");
  json j;
  j["format"] = std::string(kRegistrationResultFormat);
  j["version"] = 1;
  if (!r.ct_fiducials_file.empty()) j["ct_fiducials"] = r.ct_fiducials_file;
  if (!r.moving_file.empty()) j[r.T_ct_maxR ? "body" : "tracker_fiducials"] = r.moving_file;
  if (r.T_ct_maxR) j["marker_tool"] = r.marker_tool;
  std::size_t used = 0;
  double worst_mm = 0.0;
  for (const RegistrationResidual& e : r.residuals) {
    used += e.used ? 1 : 0;
    if (e.name == r.worst) worst_mm = e.residual_mm;
  }
  if (!r.residuals.empty()) j["fiducials_used"] = used;
  j["excluded"] = r.excluded.empty() ? json(nullptr) : json(r.excluded);
  if (r.fre_rms_mm) j["fre_rms_mm"] = *r.fre_rms_mm;
  if (r.fle_rms_mm_estimate) j["fle_rms_mm_estimate"] = *r.fle_rms_mm_estimate;
  if (!r.worst.empty()) {
    j["worst"] = r.worst;
    j["worst_residual_mm"] = worst_mm;
  }
  j["residuals"] = json::array();
  for (const RegistrationResidual& e : r.residuals) j["residuals"].push_back({{"name", e.name}, {"residual_mm", e.residual_mm}, {"used", e.used}});
  if (r.T_ct_maxR) j["T_ct_maxR"] = rows_of(*r.T_ct_maxR, "T_ct_maxR");
  else j["T_ct_tracker"] = rows_of(*r.T_ct_tracker, "T_ct_tracker");
  j["targets"] = json::array();
  for (const RegistrationTarget& t : r.targets)
    j["targets"].push_back({{"name", t.name}, {"p_ct_mm", vec_json(t.p_ct_mm, "p_ct_mm")}, {"predicted_tre_mm", t.predicted_tre_mm}});
  return j.dump(2).append("\n");
}

void write_registration_result(const std::string& path, const RegistrationResult& r) {
  write_file_atomic(path, format_registration_result(r));
}

NavSettings parse_nav_settings(const std::string& text, const std::string& source_name) {
  const json j = parse_json(text, source_name);
  if (!j.is_object()) throw IoError(source_name, "expected a JSON object");
  NavSettings s;
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it.key() != "source" && it.key() != "tools") throw IoError(source_name, std::string(it.key()).append(": unknown key"));
    if (!it.value().is_string()) throw IoError(source_name, std::string(it.key()).append(": expected a string"));
    (it.key() == "source" ? s.source : s.tools) = it.value().get<std::string>();
  }
  return s;
}

std::string format_nav_settings(const NavSettings& s) {
  json j = json::object();
  if (s.source) j["source"] = *s.source;
  if (s.tools) j["tools"] = *s.tools;
  return j.dump(2).append("\n");
}

}  // namespace og::nav
