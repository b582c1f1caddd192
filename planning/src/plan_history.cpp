// The plan history's autosave format (planning/plan_history.h).
#include "planning/plan_history.h"

#include <charconv>
#include <cstdio>
#include <filesystem>

#include "engine/error.h"
#include "engine/file_io.h"

namespace og::plan {

std::string format_plan_history(const PlanHistory& h) {
  if (h.applied > h.ops.size()) throw ArgumentError("format_plan_history: more operations applied than there are");
  if (h.base_dir.find_first_of("\r\n") != std::string::npos) throw ArgumentError("format_plan_history: the base folder holds a line break");
  std::string text = std::string(kPlanHistoryHeader).append("\n# applied ").append(std::to_string(h.applied)).append("\n");
  if (!h.base_dir.empty()) text.append("# base ").append(h.base_dir).append("\n");
  return text.append(to_script(h.ops));
}

PlanHistory parse_plan_history(const std::string& text, const std::string& source_name) {
  const std::string header = std::string(kPlanHistoryHeader).append("\n");
  if (text.rfind(header, 0) != 0) throw IoError(source_name, "not an OrthoGuide plan autosave (no header line)");
  PlanHistory h;
  bool have_applied = false, have_base = false;
  std::size_t pos = header.size();
  while (pos < text.size() && text[pos] == '#') {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    const std::string_view line(text.data() + pos, end - pos);
    if (line.rfind("# applied ", 0) == 0) {
      const std::string_view n = line.substr(10);
      std::size_t v = 0;
      const auto [p, ec] = std::from_chars(n.data(), n.data() + n.size(), v);
      if (have_applied || ec != std::errc() || p != n.data() + n.size() || n.empty())
        throw IoError(source_name, "'# applied' must come once, with a count");
      h.applied = v;
      have_applied = true;
    } else if (line.rfind("# base ", 0) == 0) {
      if (have_base) throw IoError(source_name, "'# base' comes twice");
      h.base_dir = std::string(line.substr(7));
      have_base = true;
    }
    pos = end + 1;
  }
  h.ops = parse_script(text);
  if (!have_applied) throw IoError(source_name, "no '# applied' count");
  if (h.applied > h.ops.size())
    throw IoError(source_name, std::string("'# applied ").append(std::to_string(h.applied)).append("' but the history has ")
                                   .append(std::to_string(h.ops.size())).append(" operations"));
  return h;
}

PlanHistory read_plan_history(const std::string& path) { return parse_plan_history(read_whole_file(path), path); }

void write_plan_history(const std::string& path, const PlanHistory& h) {
  std::error_code ec;
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (!dir.empty()) std::filesystem::create_directories(dir, ec);
  if (ec) throw IoError(dir.string(), std::string("cannot create the folder: ").append(ec.message()));
  write_file_atomic(path, format_plan_history(h));
}

std::string default_autosave_dir(const char* xdg_state_home, const char* home) {
  if (xdg_state_home && *xdg_state_home) return (std::filesystem::path(xdg_state_home) / "orthoguide" / "autosave").string();
  if (home && *home) return (std::filesystem::path(home) / ".local" / "state" / "orthoguide" / "autosave").string();
  return "";
}

std::string autosave_file(const std::string& folder, const std::string& case_path) {
  namespace fs = std::filesystem;
  const std::string abs = fs::absolute(case_path).lexically_normal().string();
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a 64
  for (const char c : abs) h = (h ^ std::uint64_t(static_cast<unsigned char>(c))) * 1099511628211ull;
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  fs::path leaf = fs::path(abs).filename();
  if (leaf.empty()) leaf = fs::path(abs).parent_path().filename();  // a DICOM folder given with a trailing '/'
  return (fs::path(folder) / leaf.string().append("-").append(hex).append(".ogplan-autosave")).string();
}

}  // namespace og::plan
