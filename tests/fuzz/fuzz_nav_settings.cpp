// libFuzzer harness: Navigate mode's settings file, navigate.json (navigation/chain_files.h,
// parse_nav_settings). What parses must survive a round trip through format_nav_settings.
#include "fuzz_support.h"
#include "navigation/chain_files.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text = og::fuzz::text_of(data, size);
  OG_FUZZ_BEGIN
  const og::nav::NavSettings s = og::nav::parse_nav_settings(text, "navigate.json");
  const og::nav::NavSettings back = og::nav::parse_nav_settings(og::nav::format_nav_settings(s), "navigate.json");
  if (back.source != s.source || back.tools != s.tools) std::abort();
  OG_FUZZ_END()
}
