#pragma once
// Errors the engine reports. Every message names the thing that was wrong (a file, an argument)
// and the problem, in one line, so the CLI can print it as it is.
#include <stdexcept>
#include <string>

namespace og {

/// A file could not be read or written, or its contents are not what its format says.
/// what() reads "<path>: <problem>".
class IoError : public std::runtime_error {
 public:
  IoError(const std::string& path, const std::string& problem)
      : std::runtime_error(path + ": " + problem), path_(path) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

/// A long job stopped early because its Progress::cancel flag was set.
class Cancelled : public std::runtime_error {
 public:
  Cancelled() : std::runtime_error("cancelled") {}
};

/// An argument is out of its valid range or inconsistent with the data it applies to.
class ArgumentError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

}  // namespace og
