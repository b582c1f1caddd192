// libFuzzer harness: InVesalius .inv3 metadata (XML plist), og::parse_xml_plist (declares std::invalid_argument).
#include "fuzz_support.h"
#include "engine/plist.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::parse_xml_plist(og::fuzz::text_of(data, size));
  OG_FUZZ_END(catch (const std::invalid_argument&) {})
}
