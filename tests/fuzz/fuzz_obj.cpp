// libFuzzer harness: Wavefront OBJ, og::read_obj on a file in /dev/shm.
#include "fuzz_support.h"
#include "engine/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::read_obj(og::fuzz::file_of(data, size, ".obj"));
  OG_FUZZ_END()
}
