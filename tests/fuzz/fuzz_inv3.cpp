// libFuzzer harness: InVesalius projects, og::read_inv3 (our tar reader inside the gzip stream,
// then main.plist and the matrix). Byte 0 bit 0: 0 = the rest is the uncompressed tar, gzipped
// here (so that mutations reach the tar headers rather than die in gzip's CRC); 1 = the rest is
// the file as is (the gzip layer). File in /dev/shm (`.inv3`).
#include <zlib.h>

#include "engine/volume_io.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  std::string path;
  if (data[0] & 1) {
    path = og::fuzz::file_of(data + 1, size - 1, ".inv3");
  } else {
    path = og::fuzz::file_of(data, 0, ".inv3");
    gzFile f = gzopen(path.c_str(), "wb1");
    if (!f) std::abort();
    if (size > 1 && gzwrite(f, data + 1, unsigned(size - 1)) != int(size - 1)) std::abort();
    gzclose(f);
  }
  OG_FUZZ_BEGIN
  og::read_inv3(path);
  OG_FUZZ_END()
}
