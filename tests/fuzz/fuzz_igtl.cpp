// libFuzzer harness: one OpenIGTLink message (58-byte header + body) through
// og::nav::decode_igtl_message, which never throws. The first byte's low bit asks the harness to
// fix the header's body size and CRC-64 so the fuzzer reaches the body decoding; the rest is the
// message.
#include <igtl_util.h>

#include <vector>

#include "fuzz_support.h"
#include "navigation/igtl_decode.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  constexpr std::size_t kHeader = 58;
  if (size < 1 + kHeader) {
    if (size > 1) og::nav::decode_igtl_message({data + 1, size - 1}, {});
    return 0;
  }
  std::vector<std::uint8_t> header(data + 1, data + 1 + kHeader);
  std::vector<std::uint8_t> body(data + 1 + kHeader, data + size);
  if (data[0] & 1) {
    const auto put = [&](std::size_t at, std::uint64_t v) {
      for (int i = 7; i >= 0; --i, v >>= 8) header[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v & 0xFF);
    };
    put(42, body.size());
    put(50, body.empty() ? 0 : crc64(body.data(), body.size(), 0));
  }
  const og::nav::IgtlDecoded d = og::nav::decode_igtl_message(header, body);
  if (d.outcome == og::nav::IgtlOutcome::Poses && d.poses.empty() && d.type != "QTDATA" && d.type != "TDATA")
    std::abort();  // a pose message must carry a pose
  return 0;
}
