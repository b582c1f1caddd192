// libFuzzer harness: the fiducial CSV of orthoguide register, og::nav::parse_points_csv.
#include "fuzz_support.h"
#include "navigation/fiducials.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::nav::parse_points_csv(og::fuzz::text_of(data, size), "fuzz.csv");
  OG_FUZZ_END()
}
