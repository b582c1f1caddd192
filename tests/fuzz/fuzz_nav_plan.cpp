// libFuzzer harness: the navigation plan JSON, og::plan::parse_navigation_plan.
#include "fuzz_support.h"
#include "planning/plan_export.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::plan::parse_navigation_plan(og::fuzz::text_of(data, size), "fuzz.json");
  OG_FUZZ_END()
}
