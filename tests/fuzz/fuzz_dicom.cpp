// libFuzzer harness: one DICOM file, og::read_dicom on a file in /dev/shm (GDCM parses the data set,
// uninstrumented; we fuzz what we do with it: series grouping, geometry, rescale, pixel conversion).
#include "engine/volume_io.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::read_dicom(og::fuzz::file_of(data, size, ".dcm"));
  OG_FUZZ_END()
}
