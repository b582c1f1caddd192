#pragma once
// The plan history's autosave (docs/file-formats.md, "Plan autosave"): every operation of a plan,
// the undone ones included, how many are in effect, and the folder its relative paths start in,
// written after every change so that a crash loses nothing. Text:
//   # OrthoGuide plan autosave 1
//   # applied <N>
//   # base <folder>            (optional)
//   <the plan script of all operations>
// The header lines are comments to the plan-script reader, so a script reader reads the file too.
#include <cstddef>
#include <string>
#include <vector>

#include "planning/plan_script.h"

namespace og::plan {

/// The first line of an autosave.
inline constexpr const char* kPlanHistoryHeader = "# OrthoGuide plan autosave 1";

/// A plan's whole history.
struct PlanHistory {
  std::vector<Operation> ops;  ///< every operation, in order
  std::size_t applied = 0;     ///< the first `applied` are in effect (the rest can be redone)
  std::string base_dir;        ///< where the script's relative paths start ("" = the current folder)
};

/// The autosave text of `h`. Throws og::ArgumentError when applied > ops.size() or base_dir holds
/// a line break.
std::string format_plan_history(const PlanHistory& h);
/// Parses an autosave's text strictly: the header line first, exactly one "# applied N" (a count
/// no larger than the operations), at most one "# base FOLDER", then the script. Throws
/// og::IoError(source_name, problem) or plan::ScriptError (a bad script line).
PlanHistory parse_plan_history(const std::string& text, const std::string& source_name);
/// Reads and parses `path`. Throws og::IoError / plan::ScriptError.
PlanHistory read_plan_history(const std::string& path);
/// Writes format_plan_history(h) to `path` atomically, creating its folder. Throws og::IoError.
void write_plan_history(const std::string& path, const PlanHistory& h);

/// Where autosaves go: $XDG_STATE_HOME/orthoguide/autosave, else $HOME/.local/state/orthoguide/autosave
/// ("" when neither is set or both are empty).
std::string default_autosave_dir(const char* xdg_state_home, const char* home);
/// The autosave file of case `case_path` in `folder`: "<case file name>-<FNV-1a 64 of its absolute,
/// normalised path, 16 hex digits>.ogplan-autosave", so that two cases of one file name stay apart.
std::string autosave_file(const std::string& folder, const std::string& case_path);

}  // namespace og::plan
