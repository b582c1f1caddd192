// libFuzzer harness: NIfTI-1 volume (header + voxels), og::read_nifti on a file in /dev/shm.
#include "fuzz_support.h"
#include "engine/volume_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::read_nifti(og::fuzz::file_of(data, size, ".nii"));
  OG_FUZZ_END()
}
