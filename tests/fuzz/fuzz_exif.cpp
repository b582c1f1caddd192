// libFuzzer harness: photo loading: EXIF lens data (libexif) and the photo reader, on a file in /dev/shm.
#include "fuzz_support.h"
#include "nhp/exif.h"
#include "nhp/solve.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  const std::string path = og::fuzz::file_of(data, size, ".jpg");
  try {
    og::nhp::read_exif_lens(path);
  } catch (const og::IoError&) {
  }
  og::nhp::read_photo(path);
  OG_FUZZ_END()
}
