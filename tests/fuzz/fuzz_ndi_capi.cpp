// libFuzzer harness: NDI Combined API replies. The first byte picks the parser (BX with the two
// option sets the driver uses, PHSR, ASCII/CRC check, OKAY, PHRQ, PVWR parameters), the rest is
// the reply. Declared error: og::nav::ndi::ReplyError (an og::IoError).
#include <span>
#include <string_view>

#include "fuzz_support.h"
#include "navigation/ndi_capi.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  namespace ndi = og::nav::ndi;
  const std::span<const std::uint8_t> bytes(data + 1, size - 1);
  const std::string_view text(reinterpret_cast<const char*>(data + 1), size - 1);
  OG_FUZZ_BEGIN
  switch (data[0] % 7) {
    case 0: ndi::parse_bx_reply(bytes); break;
    case 1: ndi::parse_bx_reply(bytes, ndi::bx_option::transforms | ndi::bx_option::not_normally_reported); break;
    case 2: ndi::parse_phsr_reply(text); break;
    case 3: ndi::check_ascii_reply(text); break;
    case 4: ndi::expect_okay(text); break;
    case 5: ndi::parse_phrq_reply(text); break;
    default: ndi::parse_pvwr_params(text); break;
  }
  OG_FUZZ_END()
}
