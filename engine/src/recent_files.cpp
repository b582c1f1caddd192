#include "engine/recent_files.h"

#include <algorithm>

#include "engine/error.h"

namespace og {

namespace {

std::string trimmed(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

}  // namespace

std::vector<std::string> parse_recent_files(const std::string& text, std::size_t max) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= text.size() && out.size() < max) {
    const auto end = std::min(text.find('\n', start), text.size());
    const std::string line = trimmed(text.substr(start, end - start));
    if (!line.empty() && line.find('\0') == std::string::npos && std::find(out.begin(), out.end(), line) == out.end()) out.push_back(line);
    if (end == text.size()) break;
    start = end + 1;
  }
  return out;
}

std::string format_recent_files(const std::vector<std::string>& paths) {
  std::string text;
  for (const std::string& p : paths) {
    if (p.find_first_of("\n\r") != std::string::npos) throw ArgumentError("a recent file's path holds a line break: '" + p + "'");
    text.append(p).append("\n");
  }
  return text;
}

std::vector<std::string> with_recent_file(std::vector<std::string> list, const std::string& path, std::size_t max) {
  list.erase(std::remove(list.begin(), list.end(), path), list.end());
  list.insert(list.begin(), path);
  if (list.size() > max) list.resize(max);
  return list;
}

}  // namespace og
