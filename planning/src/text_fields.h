#pragma once
// Small text helpers the planning readers share (CSV rows, numbers in fields). Internal to
// og_planning.
#include <Eigen/Core>
#include <charconv>
#include <cstdio>
#include <initializer_list>
#include <cmath>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace og::plan::text {

/// "(x, y, z) mm" with one decimal, for reports.
inline std::string fmt3(const Eigen::Vector3d& p) {
  char b[96];
  std::snprintf(b, sizeof b, "(%.1f, %.1f, %.1f) mm", p.x(), p.y(), p.z());
  return b;
}

/// The pieces joined (avoids GCC 12's false -Wrestrict on "literal" + std::string&&).
inline std::string cat(std::initializer_list<std::string_view> parts) {
  std::string out;
  for (std::string_view p : parts) out.append(p);
  return out;
}

/// `s` in single quotes for a message, control and non-ASCII bytes shown as '?', long ones cut.
inline std::string in_quotes(std::string_view s) {
  constexpr size_t kMax = 72;
  std::string q = "'";
  for (char c : s.substr(0, kMax)) {
    const auto u = static_cast<unsigned char>(c);
    q += (u < 0x20 || u >= 0x7f) ? '?' : c;
  }
  if (s.size() > kMax) q += "...";
  return q + "'";
}

/// `s` without leading and trailing spaces and tabs.
inline std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

/// ASCII lower case.
inline std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c >= 'A' && c <= 'Z') c = static_cast<char>(c - 'A' + 'a');
  return out;
}

/// The fields of `s` between separators (no quoting).
inline std::vector<std::string_view> split(std::string_view s, char sep) {
  std::vector<std::string_view> out;
  size_t start = 0;
  for (;;) {
    const size_t at = s.find(sep, start);
    if (at == std::string_view::npos) {
      out.push_back(s.substr(start));
      return out;
    }
    out.push_back(s.substr(start, at - start));
    start = at + 1;
  }
}

/// Parses the whole of `tok` as a finite double (an optional leading '+' allowed). False otherwise.
inline bool parse_finite_double(std::string_view tok, double& out) {
  if (tok.empty()) return false;
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (*b == '+') {
    ++b;
    if (b == e || *b == '-' || *b == '+') return false;
  }
  const auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && r.ptr == e && std::isfinite(out);
}

}  // namespace og::plan::text
