// Registration body: preoperative fiducial measurement in the marker frame, and its file.
#include "navigation/registration_body.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "engine/error.h"
#include "engine/file_io.h"

namespace og::nav {

namespace {

std::string fmt_g(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

bool finite3(const Eigen::Vector3d& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

Eigen::Isometry3d iso_of(const TrackerSample& s) {
  Eigen::Isometry3d T;
  T.matrix() = s.T_tracker_tool_matrix();
  return T;
}

}  // namespace

BodyFiducial measure_body_fiducial(const std::vector<TrackerSample>& samples, std::string_view marker_tool,
                                   std::string_view probe_tool, const Eigen::Vector3d& tip_probe_mm,
                                   const std::string& name, const FiducialMeasureOptions& options) {
  const std::string who = std::string("fiducial '").append(name).append("': ");
  if (marker_tool.empty() || probe_tool.empty()) throw og::ArgumentError(who + "marker and probe tool names must not be empty");
  if (marker_tool == probe_tool)
    throw og::ArgumentError(std::string(who).append("marker and probe are the same tool '").append(marker_tool).append("'"));
  if (!finite3(tip_probe_mm)) throw og::ArgumentError(who + "probe tip is not finite");
  if (!(options.max_spread_mm > 0.0) || !std::isfinite(options.max_spread_mm))
    throw og::ArgumentError(std::string(who).append("max spread must be finite and > 0, got ").append(fmt_g(options.max_spread_mm)));

  // Pair the marker and probe samples of each device frame (the last Ok sample of each wins).
  std::map<std::uint64_t, std::pair<const TrackerSample*, const TrackerSample*>> by_frame;
  for (const auto& s : samples) {
    if (s.status != ToolStatus::Ok) continue;
    if (s.name() == marker_tool) by_frame[s.device_frame].first = &s;
    else if (s.name() == probe_tool) by_frame[s.device_frame].second = &s;
  }
  std::vector<Eigen::Vector3d> pts;
  for (const auto& [frame, pair] : by_frame) {
    if (!pair.first || !pair.second) continue;
    const Eigen::Isometry3d T_tracker_marker = iso_of(*pair.first), T_tracker_probe = iso_of(*pair.second);
    const Eigen::Vector3d p = T_tracker_marker.inverse(Eigen::Isometry) * (T_tracker_probe * tip_probe_mm);
    if (finite3(p)) pts.push_back(p);
  }
  if (pts.size() < options.min_frames)
    throw og::ArgumentError(std::string(who).append(std::to_string(pts.size()))
                                .append(" frames with both '").append(marker_tool).append("' and '").append(probe_tool)
                                .append("' ok, needs at least ").append(std::to_string(options.min_frames)));
  if (pts.empty()) throw og::ArgumentError(who + "no frames");
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  double ss = 0.0;
  for (const auto& p : pts) ss += (p - mean).squaredNorm();
  const double rms = std::sqrt(ss / static_cast<double>(pts.size()));
  if (rms > options.max_spread_mm)
    throw og::ArgumentError(std::string(who).append("spread ").append(fmt_g(rms)).append(" mm RMS over ")
                                .append(std::to_string(pts.size())).append(" frames exceeds the limit ")
                                .append(fmt_g(options.max_spread_mm)).append(" mm (probe slipped or marker moved on the body?)"));
  return BodyFiducial{name, mean, rms, pts.size()};
}

void write_registration_body(const std::string& path, const RegistrationBody& body) {
  if (body.marker_tool.empty() || body.probe_tool.empty()) throw og::ArgumentError("registration body: empty tool name");
  if (body.fiducials.empty()) throw og::ArgumentError("registration body: no fiducials");
  if (!finite3(body.tip_probe_mm)) throw og::ArgumentError("registration body: probe tip is not finite");
  std::set<std::string> names;
  nlohmann::json fids = nlohmann::json::array();
  for (const auto& f : body.fiducials) {
    if (f.name.empty()) throw og::ArgumentError("registration body: empty fiducial name");
    if (!names.insert(f.name).second) throw og::ArgumentError("registration body: fiducial '" + f.name + "' appears twice");
    if (!finite3(f.p_marker_mm) || !std::isfinite(f.rms_mm))
      throw og::ArgumentError("registration body: fiducial '" + f.name + "' is not finite");
    fids.push_back({{"name", f.name}, {"x", f.p_marker_mm.x()}, {"y", f.p_marker_mm.y()}, {"z", f.p_marker_mm.z()},
                    {"rms_mm", f.rms_mm}, {"frames", f.frames}});
  }
  nlohmann::ordered_json j;
  j["format"] = kRegistrationBodyFormat;
  j["version"] = kRegistrationBodyVersion;
  j["marker_tool"] = body.marker_tool;
  j["probe_tool"] = body.probe_tool;
  j["tip_probe_mm"] = {body.tip_probe_mm.x(), body.tip_probe_mm.y(), body.tip_probe_mm.z()};
  j["fiducials"] = fids;
  og::write_file_atomic(path, j.dump(2).append("\n"));
}

namespace {

using nlohmann::json;

const json& field(const std::string& path, const json& obj, const std::string& where, const char* key) {
  const auto it = obj.find(key);
  if (it == obj.end()) throw og::IoError(path, std::string(where).append("missing field \"").append(key).append("\""));
  return *it;
}

std::string str_field(const std::string& path, const json& obj, const std::string& where, const char* key) {
  const json& v = field(path, obj, where, key);
  if (!v.is_string()) throw og::IoError(path, std::string(where).append("\"").append(key).append("\" must be a string"));
  std::string s = v.get<std::string>();
  if (s.empty()) throw og::IoError(path, std::string(where).append("\"").append(key).append("\" must not be empty"));
  return s;
}

double num_field(const std::string& path, const json& v, const std::string& where, const std::string& key) {
  if (!v.is_number()) throw og::IoError(path, std::string(where).append("\"").append(key).append("\" must be a number"));
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw og::IoError(path, std::string(where).append("\"").append(key).append("\" is not finite"));
  return d;
}

void only_keys(const std::string& path, const json& obj, const std::string& where, const std::set<std::string>& allowed) {
  for (const auto& [k, v] : obj.items())
    if (!allowed.count(k)) throw og::IoError(path, std::string(where).append("unknown field \"").append(k).append("\""));
}

}  // namespace

RegistrationBody read_registration_body(const std::string& path) {
  const std::string text = og::read_whole_file(path);
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {  // also out_of_range.406: a number beyond double
    throw og::IoError(path, std::string("not JSON: ").append(e.what()));
  }
  if (!j.is_object()) throw og::IoError(path, "not a JSON object");
  const std::string top;
  const json& format = field(path, j, top, "format");
  if (!format.is_string() || format.get<std::string>() != kRegistrationBodyFormat)
    throw og::IoError(path, std::string("\"format\" is not \"").append(kRegistrationBodyFormat).append("\""));
  const json& version = field(path, j, top, "version");
  if (!version.is_number_integer()) throw og::IoError(path, "\"version\" must be an integer");
  const auto ver = version.get<long long>();
  if (ver < 1 || ver > kRegistrationBodyVersion)
    throw og::IoError(path, std::string("\"version\" ").append(std::to_string(ver)).append(" is not supported (newest: ")
                                .append(std::to_string(kRegistrationBodyVersion)).append(")"));
  only_keys(path, j, top, {"format", "version", "marker_tool", "probe_tool", "tip_probe_mm", "fiducials"});
  RegistrationBody body;
  body.marker_tool = str_field(path, j, top, "marker_tool");
  body.probe_tool = str_field(path, j, top, "probe_tool");
  const json& tip = field(path, j, top, "tip_probe_mm");
  if (!tip.is_array() || tip.size() != 3) throw og::IoError(path, "\"tip_probe_mm\" must be an array of 3 numbers");
  for (int k = 0; k < 3; ++k) body.tip_probe_mm[k] = num_field(path, tip[static_cast<std::size_t>(k)], top, "tip_probe_mm");
  const json& fids = field(path, j, top, "fiducials");
  if (!fids.is_array()) throw og::IoError(path, "\"fiducials\" must be an array");
  if (fids.empty()) throw og::IoError(path, "\"fiducials\" is empty");
  std::set<std::string> names;
  for (std::size_t i = 0; i < fids.size(); ++i) {
    const std::string where = std::string("fiducials[").append(std::to_string(i)).append("]: ");
    const json& f = fids[i];
    if (!f.is_object()) throw og::IoError(path, where + "must be an object");
    only_keys(path, f, where, {"name", "x", "y", "z", "rms_mm", "frames"});
    BodyFiducial bf;
    bf.name = str_field(path, f, where, "name");
    if (!names.insert(bf.name).second) throw og::IoError(path, std::string(where).append("fiducial '").append(bf.name).append("' appears twice"));
    const char* axes[] = {"x", "y", "z"};
    for (int k = 0; k < 3; ++k) bf.p_marker_mm[k] = num_field(path, field(path, f, where, axes[k]), where, axes[k]);
    bf.rms_mm = num_field(path, field(path, f, where, "rms_mm"), where, "rms_mm");
    if (bf.rms_mm < 0) throw og::IoError(path, where + "\"rms_mm\" is negative");
    const json& frames = field(path, f, where, "frames");
    if (!frames.is_number_unsigned()) throw og::IoError(path, where + "\"frames\" must be a non-negative integer");
    bf.frames = frames.get<std::size_t>();
    body.fiducials.push_back(std::move(bf));
  }
  return body;
}

}  // namespace og::nav
