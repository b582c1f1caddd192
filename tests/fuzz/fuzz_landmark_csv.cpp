// libFuzzer harness: landmark CSV, og::plan::parse_landmarks_csv.
#include "fuzz_support.h"
#include "planning/landmarks.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::plan::parse_landmarks_csv(og::fuzz::text_of(data, size), "fuzz.csv");
  OG_FUZZ_END()
}
