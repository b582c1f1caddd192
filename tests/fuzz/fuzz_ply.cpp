// libFuzzer harness: PLY (ASCII, binary LE/BE), og::read_ply on a file in /dev/shm.
#include "fuzz_support.h"
#include "engine/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::read_ply(og::fuzz::file_of(data, size, ".ply"));
  OG_FUZZ_END()
}
