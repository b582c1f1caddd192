#pragma once
// Command-line argument handling shared by the subcommands: strict, every problem named.
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace og::cli {

/// A usage problem: printed as "orthoguide <cmd>: <message>" with exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Parsed arguments: positionals in order, and options (--name value / --flag).
struct Args {
  std::vector<std::string> positional;
  std::map<std::string, std::string> options;  // flags map to ""

  bool flag(const std::string& name) const { return options.count(name) != 0; }
  std::optional<std::string> value(const std::string& name) const;
  /// The option as a number in [lo, hi]; throws UsageError naming the option and the bad value.
  std::optional<double> number(const std::string& name, double lo, double hi) const;
};

/// Parses argv[first..]. `flags` take no value, `valued` take one; anything else starting with
/// "--" is a UsageError.
Args parse(int argc, char** argv, int first, const std::vector<std::string>& flags,
           const std::vector<std::string>& valued);

}  // namespace og::cli
