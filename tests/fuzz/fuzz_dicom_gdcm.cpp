// fuzz.sh: hunt-only (not in the default or CI runs: name it, tools/fuzz.sh -t 300 dicom_gdcm)
// libFuzzer harness: one DICOM file, og::read_dicom_in_process on a file in /dev/shm (in process, so
// that libFuzzer sees the coverage and GDCM's crashes, which read_dicom's child process would
// contain). GDCM parses, uninstrumented; we fuzz our structure walk and what we do with GDCM's
// result: series grouping, geometry, rescale, pixel conversion. It finds GDCM's own assertions and
// crashes (docs/bad-input.md), which read_dicom contains: a hunting tool, not a pass/fail check.
#include "engine/volume_io.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::read_dicom_in_process(og::fuzz::file_of(data, size, ".dcm"));
  OG_FUZZ_END()
}
