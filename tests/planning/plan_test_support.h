#pragma once
// Helpers the plan-script tests share.
#include <string>

#include "planning/plan_script.h"

namespace og::plan::test {

/// The ScriptError message parsing `text` gives ("" when it parses).
inline std::string script_error_of(const std::string& text) {
  try {
    parse_script(text);
  } catch (const ScriptError& e) {
    return e.what();
  }
  return "";
}

}  // namespace og::plan::test
