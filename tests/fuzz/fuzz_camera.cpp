// libFuzzer harness: NHP camera files, og::nhp::read_camera_json on a file in /dev/shm.
#include "fuzz_support.h"
#include "nhp/calibration.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::nhp::read_camera_json(og::fuzz::file_of(data, size, ".json"));
  OG_FUZZ_END()
}
