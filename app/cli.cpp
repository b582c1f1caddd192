#include "cli.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

namespace og::cli {

std::optional<std::string> Args::value(const std::string& name) const {
  auto it = options.find(name);
  if (it == options.end()) return std::nullopt;
  return it->second;
}

std::optional<double> Args::number(const std::string& name, double lo, double hi) const {
  auto v = value(name);
  if (!v) return std::nullopt;
  const char* s = v->c_str();
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod(s, &end);
  if (end == s || *end != '\0' || errno == ERANGE || !std::isfinite(d))
    throw UsageError("--" + name + " needs a number, got '" + *v + "'");
  if (d < lo || d > hi) {
    std::ostringstream m;
    m << "--" << name << " must be between " << lo << " and " << hi << ", got " << *v;
    throw UsageError(m.str());
  }
  return d;
}

Args parse(int argc, char** argv, int first, const std::vector<std::string>& flags,
           const std::vector<std::string>& valued) {
  auto in = [](const std::vector<std::string>& set, const std::string& s) {
    for (const auto& x : set)
      if (x == s) return true;
    return false;
  };
  Args a;
  for (int i = first; i < argc; ++i) {
    std::string s = argv[i];
    if (s.rfind("--", 0) == 0 && s.size() > 2) {
      std::string name = s.substr(2), val;
      const size_t eq = name.find('=');
      const bool has_eq = eq != std::string::npos;
      if (has_eq) {
        val = name.substr(eq + 1);
        name = name.substr(0, eq);
      }
      if (in(flags, name)) {
        if (has_eq) throw UsageError("--" + name + " takes no value");
        a.options[name] = "";
      } else if (in(valued, name)) {
        if (!has_eq) {
          if (i + 1 >= argc) throw UsageError("--" + name + " needs a value");
          val = argv[++i];
        }
        a.options[name] = val;
      } else {
        throw UsageError("unknown option --" + name);
      }
    } else {
      a.positional.push_back(s);
    }
  }
  return a;
}

}  // namespace og::cli
