// libFuzzer harness: the plan history's autosave (planning/plan_history.h, parse_plan_history).
// What parses must come back the same through format_plan_history.
#include "fuzz_support.h"
#include "planning/plan_history.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text = og::fuzz::text_of(data, size);
  OG_FUZZ_BEGIN
  const og::plan::PlanHistory h = og::plan::parse_plan_history(text, "a.ogplan-autosave");
  const og::plan::PlanHistory back = og::plan::parse_plan_history(og::plan::format_plan_history(h), "a.ogplan-autosave");
  if (back.applied != h.applied || back.base_dir != h.base_dir || back.ops.size() != h.ops.size()) std::abort();
  OG_FUZZ_END(catch (const og::plan::ScriptError&) {})
}
