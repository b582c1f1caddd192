// libFuzzer harness: registration body files, og::nav::read_registration_body on a file in /dev/shm.
#include "fuzz_support.h"
#include "navigation/registration_body.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::nav::read_registration_body(og::fuzz::file_of(data, size, ".json"));
  OG_FUZZ_END()
}
