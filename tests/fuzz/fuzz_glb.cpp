// libFuzzer harness: glTF binary, og::read_glb on a file in /dev/shm.
#include "fuzz_support.h"
#include "engine/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::read_glb(og::fuzz::file_of(data, size, ".glb"));
  OG_FUZZ_END()
}
