// libFuzzer harness: simulator scenario JSON, og::nav::parse_scenario.
#include "fuzz_support.h"
#include "navigation/scenario.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::nav::parse_scenario(og::fuzz::text_of(data, size), "fuzz.json");
  OG_FUZZ_END()
}
