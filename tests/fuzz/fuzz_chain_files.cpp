// libFuzzer harness: the guide's registration and chain-calibration files (navigation/chain_files.h).
// Byte 0 bit 0 picks the reader: 0 parse_registration_result, 1 parse_chain_calibration; the rest
// is the JSON text.
#include "fuzz_support.h"
#include "navigation/chain_files.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string text = og::fuzz::text_of(data + 1, size - 1);
  OG_FUZZ_BEGIN
  if ((data[0] & 1) == 0) og::nav::parse_registration_result(text, "reg.json");
  else og::nav::parse_chain_calibration(text, "calibration.json");
  OG_FUZZ_END()
}
