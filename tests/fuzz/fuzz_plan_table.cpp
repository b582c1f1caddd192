// libFuzzer harness: the plan table CSV (planned movements), og::plan::parse_plan_table.
#include "fuzz_support.h"
#include "planning/relocation.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::plan::parse_plan_table(og::fuzz::text_of(data, size), "fuzz.csv");
  OG_FUZZ_END()
}
