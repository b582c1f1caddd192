// Inputs found by the fuzz harnesses (tests/fuzz, docs/bad-input.md) that once crashed or hit UB
// in the engine's readers; each test is named after its input.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "engine/error.h"
#include "engine/volume_io.h"
#include "test_support.h"

namespace {

// fuzz_nifti crash-adfcccd0: vox_offset = 1.18e33 (a finite whole float) was cast to size_t: UB.
TEST(FuzzRegressions, NiftiHugeVoxOffset_crash_adfcccd0) {
  std::string h(352, '\0');
  const auto put = [&](std::size_t at, const auto v) { std::memcpy(&h[at], &v, sizeof v); };
  put(0, std::int32_t{348});
  const std::int16_t dim[8] = {3, 2, 2, 2, 1, 1, 1, 1};
  std::memcpy(&h[40], dim, sizeof dim);
  put(70, std::int16_t{4});   // int16
  put(72, std::int16_t{16});
  const float pixdim[8] = {1, 1, 1, 1, 1, 1, 1, 1};
  std::memcpy(&h[76], pixdim, sizeof pixdim);
  put(108, 1.1834e33f);       // vox_offset
  std::memcpy(&h[344], "n+1\0", 4);
  og::test::TempFolder dir;
  const std::string path = dir.file("huge_offset.nii");
  og::test::write_bytes(path, h + std::string(16, '\0'));
  try {
    og::read_nifti(path);
    FAIL() << "accepted vox_offset 1.18e33";
  } catch (const og::IoError& e) {
    EXPECT_NE(std::string(e.what()).find("bad vox_offset"), std::string::npos) << e.what();
  }
}

}  // namespace
