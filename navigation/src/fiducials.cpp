// Fiducial CSV reader (moved here from app/cli_nav.cpp so it can be tested and fuzzed).
#include "navigation/fiducials.h"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "engine/error.h"
#include "engine/file_io.h"

namespace og::nav {

namespace {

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

}  // namespace

std::vector<NamedPoint> parse_points_csv(std::string_view text, const std::string& path) {
  std::vector<NamedPoint> pts;
  std::istringstream in{std::string(text)};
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

std::vector<NamedPoint> read_points_csv(const std::string& path) { return parse_points_csv(og::read_whole_file(path), path); }

}  // namespace og::nav
