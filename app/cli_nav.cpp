// orthoguide register: paired-fiducial registration of tracker-frame points onto CT points, read
// from "name,x,y,z" CSV files and paired by name; prints FRE, residuals, T_ct_tracker and the
// predicted TRE at targets. The algorithms live in og_navigation.
#include "cli_nav.h"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli.h"
#include "engine/error.h"
#include "engine/file_io.h"
#include "navigation/registration.h"

namespace og::app {

namespace {

using og::cli::UsageError;

/// A named point from a CSV file, with the line it came from.
struct NamedPoint {
  std::string name;
  Eigen::Vector3d p_mm;
};

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// "name,x,y,z" per line; blank lines and '#' comments skipped; an optional first line header
// "name,x,y,z". Names must be unique and non-empty.
std::vector<NamedPoint> read_points_csv(const std::string& path) {
  const std::string text = og::read_whole_file(path);
  std::vector<NamedPoint> pts;
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  bool content_seen = false;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    std::vector<std::string> f;
    std::string cell;
    std::istringstream cells(t);
    while (std::getline(cells, cell, ',')) f.push_back(trim(cell));
    if (!t.empty() && t.back() == ',') f.push_back("");
    const std::string where = std::string("line ").append(std::to_string(line_no)).append(": ");
    if (!content_seen && f.size() == 4 && lower(f[0]) == "name" && lower(f[1]) == "x" && lower(f[2]) == "y" && lower(f[3]) == "z") {
      content_seen = true;
      continue;
    }
    content_seen = true;
    if (f.size() != 4)
      throw og::IoError(path, std::string(where).append("needs 4 fields name,x,y,z, got ").append(std::to_string(f.size())));
    if (f[0].empty()) throw og::IoError(path, std::string(where).append("empty name"));
    NamedPoint np{f[0], Eigen::Vector3d::Zero()};
    const char* axis[] = {"x", "y", "z"};
    for (int k = 0; k < 3; ++k) {
      const std::string& s = f[static_cast<std::size_t>(k + 1)];
      char* end = nullptr;
      errno = 0;
      const double v = std::strtod(s.c_str(), &end);
      if (s.empty() || end != s.c_str() + s.size() || errno == ERANGE || !std::isfinite(v))
        throw og::IoError(path, std::string(where).append(axis[k]).append(" of '").append(np.name).append("' is not a number: '").append(s).append("'"));
      np.p_mm[k] = v;
    }
    for (const auto& q : pts)
      if (q.name == np.name) throw og::IoError(path, std::string(where).append("fiducial '").append(np.name).append("' appears twice"));
    pts.push_back(std::move(np));
  }
  if (pts.empty()) throw og::IoError(path, "no points (expected lines name,x,y,z)");
  return pts;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s.append(s.empty() ? "" : ", ").append(x);
  return s;
}

std::string fixed(double v, int prec) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", prec, v);
  return buf;
}

}  // namespace

int cmd_register(int argc, char** argv) {
  const auto a = og::cli::parse(argc, argv, 2, {"json"}, {"ct", "tracker", "exclude", "targets", "out"});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  const auto ct_path = a.value("ct"), trk_path = a.value("tracker");
  if (!ct_path || ct_path->empty()) throw UsageError("needs --ct FID_CT.csv (fiducials in the CT frame: name,x,y,z mm)");
  if (!trk_path || trk_path->empty()) throw UsageError("needs --tracker FID_TRK.csv (the same fiducials in the tracker frame)");
  const auto ct = read_points_csv(*ct_path);
  const auto trk = read_points_csv(*trk_path);

  // Pair by name, in the CT file's order.
  std::map<std::string, Eigen::Vector3d> trk_by_name;
  for (const auto& p : trk) trk_by_name[p.name] = p.p_mm;
  std::vector<std::string> missing, extra;
  for (const auto& p : ct)
    if (!trk_by_name.count(p.name)) missing.push_back(p.name);
  for (const auto& p : trk) {
    bool found = false;
    for (const auto& q : ct) found = found || q.name == p.name;
    if (!found) extra.push_back(p.name);
  }
  if (!missing.empty() || !extra.empty()) {
    std::string problem = "fiducials do not match " + *ct_path + ":";
    if (!missing.empty()) problem.append(" missing here: ").append(join(missing)).append(extra.empty() ? "" : ";");
    if (!extra.empty()) problem.append(" not in the CT file: ").append(join(extra));
    throw og::IoError(*trk_path, problem);
  }
  std::vector<Eigen::Vector3d> fixed_ct, moving_trk;
  for (const auto& p : ct) {
    fixed_ct.push_back(p.p_mm);
    moving_trk.push_back(trk_by_name[p.name]);
  }

  std::size_t excluded = og::nav::Registration::npos;
  if (const auto ex = a.value("exclude")) {
    for (std::size_t i = 0; i < ct.size(); ++i)
      if (ct[i].name == *ex) excluded = i;
    if (excluded == og::nav::Registration::npos) throw UsageError("--exclude: no fiducial named '" + *ex + "' in " + *ct_path);
  }
  const std::size_t n_used = ct.size() - (excluded == og::nav::Registration::npos ? 0 : 1);
  if (n_used < 3)
    throw og::IoError(*ct_path, std::string("needs at least 3 fiducials for a registration, ").append(std::to_string(n_used)).append(" used"));

  og::nav::Registration reg;
  try {
    reg = excluded == og::nav::Registration::npos ? og::nav::register_points(fixed_ct, moving_trk)
                                                  : og::nav::register_points_excluding(fixed_ct, moving_trk, excluded);
  } catch (const og::ArgumentError& e) {
    throw og::IoError(*ct_path, e.what());
  }

  // FLE from FRE (Fitzpatrick: <FRE^2> = (1 - 2/N) FLE^2), so FLE^2 = FRE^2 N / (N - 2).
  const double N = static_cast<double>(n_used);
  const double fle_rms_mm = reg.fre_rms_mm * std::sqrt(N / (N - 2.0));
  std::vector<NamedPoint> targets;
  std::vector<double> tre_mm;
  if (const auto tp = a.value("targets")) {
    targets = read_points_csv(*tp);
    std::vector<Eigen::Vector3d> used_ct;
    for (std::size_t i = 0; i < ct.size(); ++i)
      if (i != excluded) used_ct.push_back(fixed_ct[i]);
    for (const auto& t : targets) {
      try {
        tre_mm.push_back(og::nav::predicted_tre_mm(used_ct, fle_rms_mm, t.p_mm));
      } catch (const og::ArgumentError& e) {
        throw og::IoError(*tp, std::string("target '").append(t.name).append("': ").append(e.what()));
      }
    }
  }

  nlohmann::json j;
  j["format"] = "orthoguide-registration";
  j["version"] = 1;
  j["ct_fiducials"] = *ct_path;
  j["tracker_fiducials"] = *trk_path;
  j["fiducials_used"] = n_used;
  j["excluded"] = excluded == og::nav::Registration::npos ? nlohmann::json(nullptr) : nlohmann::json(ct[excluded].name);
  j["fre_rms_mm"] = reg.fre_rms_mm;
  j["fle_rms_mm_estimate"] = fle_rms_mm;
  j["worst"] = ct[reg.worst_index].name;
  j["worst_residual_mm"] = reg.residual_mm[reg.worst_index];
  j["residuals"] = nlohmann::json::array();
  for (std::size_t i = 0; i < ct.size(); ++i)
    j["residuals"].push_back({{"name", ct[i].name}, {"residual_mm", reg.residual_mm[i]}, {"used", i != excluded}});
  j["T_ct_tracker"] = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < 4; ++c) row.push_back(reg.T_ct_tracker.matrix()(r, c));
    j["T_ct_tracker"].push_back(row);
  }
  j["targets"] = nlohmann::json::array();
  for (std::size_t i = 0; i < targets.size(); ++i)
    j["targets"].push_back({{"name", targets[i].name},
                            {"p_ct_mm", {targets[i].p_mm.x(), targets[i].p_mm.y(), targets[i].p_mm.z()}},
                            {"predicted_tre_mm", tre_mm[i]}});

  if (const auto out = a.value("out")) {
    if (out->empty()) throw UsageError("--out needs a file name");
    og::write_file_atomic(*out, j.dump(2).append("\n"));
  }
  if (a.flag("json")) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << "registration of " << n_used << " fiducials"
            << (excluded == og::nav::Registration::npos ? std::string() : std::string(" (excluded: ").append(ct[excluded].name).append(")"))
            << "\nFRE (RMS): " << fixed(reg.fre_rms_mm, 3) << " mm   FLE estimate: " << fixed(fle_rms_mm, 3) << " mm\n"
            << "residuals, mm:\n";
  for (std::size_t i = 0; i < ct.size(); ++i)
    std::cout << "  " << ct[i].name << "  " << fixed(reg.residual_mm[i], 3) << (i == excluded ? "  (excluded)" : "")
              << (i == reg.worst_index ? "  (worst)" : "") << "\n";
  std::cout << "worst fiducial: " << ct[reg.worst_index].name << " (" << fixed(reg.residual_mm[reg.worst_index], 3) << " mm)\n"
            << "T_ct_tracker:\n";
  for (int r = 0; r < 4; ++r) {
    std::cout << " ";
    for (int c = 0; c < 4; ++c) std::cout << " " << fixed(reg.T_ct_tracker.matrix()(r, c), c == 3 ? 3 : 6);
    std::cout << "\n";
  }
  if (!targets.empty()) {
    std::cout << "predicted TRE, mm:\n";
    for (std::size_t i = 0; i < targets.size(); ++i) std::cout << "  " << targets[i].name << "  " << fixed(tre_mm[i], 3) << "\n";
  }
  if (const auto out = a.value("out")) std::cout << "written: " << *out << "\n";
  return 0;
}

}  // namespace og::app
