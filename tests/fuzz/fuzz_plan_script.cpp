// libFuzzer harness: the plan script, og::plan::parse_script (declares og::plan::ScriptError).
#include "fuzz_support.h"
#include "planning/plan_script.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::plan::parse_script(og::fuzz::text_of(data, size));
  OG_FUZZ_END(catch (const og::plan::ScriptError&) {})
}
