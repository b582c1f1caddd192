// libFuzzer harness: the probe tip of a pivot calibration, `orthoguide pivot --out`
// (navigation/chain_files.h, parse_probe_tip). What parses is a named tool with a finite tip.
#include <cmath>

#include "fuzz_support.h"
#include "navigation/chain_files.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text = og::fuzz::text_of(data, size);
  OG_FUZZ_BEGIN
  const og::nav::ProbeTip t = og::nav::parse_probe_tip(text, "probe-tip.json");
  if (t.tool.empty() || !t.tip_probe_mm.allFinite()) std::abort();
  OG_FUZZ_END()
}
