// libFuzzer harness: one DICOM file through og::read_dicom, as the app reads it: GDCM and our
// structure walk in a child process (engine/isolated.h). A finding here is a crash, leak or UB in
// this process: the reader process protocol, the volume's unpacking, or a GDCM failure that was
// not turned into an og::IoError. GDCM's own crashes in the child are the expected IoError; hunt
// them in process with the dicom_gdcm harness.
#include "engine/volume_io.h"
#include "fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::read_dicom(og::fuzz::file_of(data, size, ".dcm"));
  OG_FUZZ_END()
}
