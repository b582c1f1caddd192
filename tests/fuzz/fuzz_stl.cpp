// libFuzzer harness: STL (binary and ASCII), og::read_stl on a file in /dev/shm.
#include "fuzz_support.h"
#include "engine/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::read_stl(og::fuzz::file_of(data, size, ".stl"));
  OG_FUZZ_END()
}
