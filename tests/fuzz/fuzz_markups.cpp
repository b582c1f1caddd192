// libFuzzer harness: Slicer markups JSON landmarks, og::plan::parse_landmarks_markups_json.
#include "fuzz_support.h"
#include "planning/landmarks.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::plan::parse_landmarks_markups_json(og::fuzz::text_of(data, size), "fuzz.mrk.json");
  OG_FUZZ_END()
}
