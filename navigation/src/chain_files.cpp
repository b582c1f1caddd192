// The registration-result and chain-calibration readers shared by the app and the CLI.
#include "navigation/chain_files.h"

#include <nlohmann/json.hpp>

#include <cmath>

#include "engine/error.h"
#include "engine/file_io.h"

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

// A rigid 4x4 from JSON rows; IoError(source, "<key>: <problem>") otherwise.
Eigen::Isometry3d rigid_of(const json& v, const std::string& source, const std::string& key) {
  const std::string expected = std::string(key).append(": expected 4 rows of 4 finite numbers (a rigid transform)");
  if (!v.is_array() || v.size() != 4) throw IoError(source, expected);
  Eigen::Matrix4d m;
  for (std::size_t r = 0; r < 4; ++r) {
    if (!v[r].is_array() || v[r].size() != 4) throw IoError(source, expected);
    for (std::size_t c = 0; c < 4; ++c) {
      if (!v[r][c].is_number() || !std::isfinite(v[r][c].get<double>())) throw IoError(source, expected);
      m(static_cast<int>(r), static_cast<int>(c)) = v[r][c].get<double>();
    }
  }
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() <= 0 ||
      (m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 1e-12)
    throw IoError(source, std::string(key).append(
                              ": not a rigid transform (rotation not orthonormal with det 1, or last row not 0 0 0 1)"));
  Eigen::Isometry3d T;
  T.matrix() = m;
  return T;
}

json rows_of(const Eigen::Isometry3d& T, const char* key) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) {
    json row = json::array();
    for (int c = 0; c < 4; ++c) {
      if (!std::isfinite(T.matrix()(r, c))) throw ArgumentError(std::string(key).append(": not finite"));
      row.push_back(T.matrix()(r, c));
    }
    rows.push_back(row);
  }
  return rows;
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

}  // namespace og::nav
