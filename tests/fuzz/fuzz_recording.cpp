// libFuzzer harness: tracker recordings (JSON lines), og::nav::read_recording on a file in /dev/shm.
#include "fuzz_support.h"
#include "navigation/recording.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  OG_FUZZ_BEGIN
  og::nav::read_recording(og::fuzz::file_of(data, size, ".jsonl"));
  OG_FUZZ_END()
}
