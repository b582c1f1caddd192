#include "engine/paths.h"

#include <cstdlib>

namespace og {

std::string cache_dir() {
  std::string cache;
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) {
    cache = x;
  } else if (const char* h = std::getenv("HOME"); h && *h) {
    cache = std::string(h) + "/.cache";
  } else {
    cache = "/tmp";
  }
  return cache + "/orthoguide";
}

std::string sample_case_path() {
  if (const char* p = std::getenv("OG_SAMPLE_CASE"); p && *p) return p;
  return cache_dir() + "/samples/Cranium.inv3";
}

std::string volume_path_of(const std::string& arg) { return arg == "sample" ? sample_case_path() : arg; }

}  // namespace og
