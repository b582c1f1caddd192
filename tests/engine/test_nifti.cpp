// The NIfTI-1 reader against files written by nibabel (tests/tools/make_test_data.py): values,
// geometry in LPS from sform / qform / pixdim, every datatype with scaling, and bad inputs.
#include <gtest/gtest.h>

#include <Eigen/LU>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "engine/error.h"
#include "engine/volume.h"
#include "engine/volume_io.h"
#include "test_support.h"

namespace {

using nlohmann::json;
namespace fs = std::filesystem;

const std::string kData = OG_TEST_DATA_DIR;

using og::test::io_error_of;
using og::test::load_json;
using og::test::values_of;

/// The expected entry for `file` (a name in nifti/), or a test failure.
json entry(const std::string& file) {
  const json e = load_json("nifti/expected.json");
  for (const auto& f : e["files"])
    if (fs::path(f["file"].get<std::string>()).filename() == file) return f;
  ADD_FAILURE() << file << " not in nifti/expected.json";
  return json::object();
}

void expect_geometry(const og::Volume& v, const json& e, double tol = 1e-5) {
  ASSERT_EQ(v.dims[0], e["dims"][0].get<int>());
  ASSERT_EQ(v.dims[1], e["dims"][1].get<int>());
  ASSERT_EQ(v.dims[2], e["dims"][2].get<int>());
  ASSERT_EQ(v.voxels.size(), v.voxel_count());
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(v.spacing_mm[a], e["spacing"][size_t(a)].get<double>(), 1e-6) << "spacing " << a;
    EXPECT_NEAR(v.origin_mm[a], e["origin"][size_t(a)].get<double>(), tol) << "origin " << a;
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(v.direction(a, c), e["direction"][size_t(a)][size_t(c)].get<double>(), tol)
          << "direction (" << a << ", " << c << ")";
  }
}

/// Reads nifti/<file> and checks it against its expected entry.
void expect_reads_as_expected(const std::string& file) {
  SCOPED_TRACE(file);
  const json e = entry(file);
  ASSERT_FALSE(e.empty());
  const og::Volume v = og::read_nifti(e["file"].get<std::string>());
  expect_geometry(v, e);
  EXPECT_EQ(v.source_format, "nifti");
  if (e.contains("values")) {
    EXPECT_EQ(v.voxels, values_of(e["values"]));
  }
}

void expect_rejected(const std::string& name, const std::vector<std::string>& words) {
  SCOPED_TRACE(name);
  const std::string msg = io_error_of([&] { og::read_nifti(kData + "/bad/" + name); });
  EXPECT_NE(msg.find(name), std::string::npos) << "file name not in: " << msg;
  for (const auto& w : words) EXPECT_NE(msg.find(w), std::string::npos) << "\"" << w << "\" not in: " << msg;
}

TEST(NiftiReader, TakesTheGeometryOfAnObliqueSformAndConvertsItToLps) { expect_reads_as_expected("sform_oblique.nii"); }

TEST(NiftiReader, TakesTheGeometryOfAQformWithAMirroredAxisFromGzip) {
  expect_reads_as_expected("qform_only_mirrored.nii.gz");
  const og::Volume v = og::read_nifti(kData + "/nifti/qform_only_mirrored.nii.gz");
  EXPECT_LT(v.direction.determinant(), 0.0);  // qfac = -1, then RAS -> LPS keeps it mirrored
}

TEST(NiftiReader, PrefersTheSformWhenBothAreSet) { expect_reads_as_expected("sform_and_qform.nii.gz"); }

TEST(NiftiReader, UsesPixdimAloneWhenNeitherTransformIsSet) { expect_reads_as_expected("no_transform.nii"); }

TEST(NiftiReader, ReadsABigEndianFile) { expect_reads_as_expected("big_endian.nii"); }

TEST(NiftiReader, ReadsAFourDimensionalFileWithASingleVolume) { expect_reads_as_expected("singleton_4d.nii.gz"); }

TEST(NiftiReader, ConvertsEveryDatatypeAfterScaling) {
  for (const char* t : {"uint8", "int8", "int16", "uint16", "int32", "float32", "float64"})
    expect_reads_as_expected(std::string("dtype_") + t + ".nii");
}

TEST(NiftiReader, ReadsTheSampleVoxelIdenticalToItsDicomSeries) {
  const json e = entry("sample.nii.gz");
  ASSERT_FALSE(e.empty());
  const og::Volume v = og::read_volume(e["file"].get<std::string>());
  expect_geometry(v, e);
  const json d = load_json("sample_dicom_expected.json");
  expect_geometry(v, d, 1e-5);  // same place as the DICOM series
  std::vector<int16_t> want(v.voxel_count());
  std::ifstream f(e["raw"].get<std::string>(), std::ios::binary);
  f.read(reinterpret_cast<char*>(want.data()), std::streamsize(want.size() * sizeof(int16_t)));
  ASSERT_TRUE(f.good());
  EXPECT_TRUE(v.voxels == want);
  int64_t sum = 0;
  for (int16_t x : v.voxels) sum += x;
  EXPECT_EQ(sum, e["sum"].get<int64_t>());
}

TEST(NiftiReader, RefusesATruncatedHeader) { expect_rejected("truncated_header.nii", {"truncated header"}); }

TEST(NiftiReader, RefusesTruncatedVoxelData) { expect_rejected("truncated_data.nii", {"truncated voxel data"}); }

TEST(NiftiReader, RefusesCorruptGzipData) { expect_rejected("corrupt_gzip.nii.gz", {"gzip"}); }

TEST(NiftiReader, RefusesATruncatedGzipStream) { expect_rejected("truncated_gzip.nii.gz", {"truncated"}); }

TEST(NiftiReader, RefusesABadMagic) { expect_rejected("bad_magic.nii", {"magic", "xy1"}); }

TEST(NiftiReader, RefusesAFileThatIsNotNifti) { expect_rejected("not_nifti.nii", {"not a NIfTI-1 file"}); }

TEST(NiftiReader, RefusesAZeroDimension) { expect_rejected("bad_dims.nii", {"dim[2] = 0"}); }

TEST(NiftiReader, RefusesANegativeDimension) { expect_rejected("negative_dims.nii", {"dim[2] = -4"}); }

TEST(NiftiReader, RefusesAZeroVoxelSize) { expect_rejected("bad_pixdim.nii", {"pixdim[2] = 0"}); }

TEST(NiftiReader, RefusesANanVoxelSize) { expect_rejected("nan_pixdim.nii", {"pixdim[1]"}); }

TEST(NiftiReader, RefusesAnUnsupportedDatatype) { expect_rejected("bad_datatype.nii", {"datatype 128", "RGB24"}); }

TEST(NiftiReader, RefusesSeveralVolumes) { expect_rejected("four_d.nii", {"4-D", "2 volumes"}); }

TEST(NiftiReader, RefusesAValueOutsideTheInt16RangeNamingIt) { expect_rejected("out_of_range.nii", {"40000", "int16"}); }

TEST(NiftiReader, RefusesATwoFilePairHeader) {
  expect_rejected("pair.hdr", {"pair", "ni1"});
  expect_rejected("pair_header_named.nii", {"pair", "ni1"});
}

TEST(NiftiReader, RefusesAMissingFile) {
  const std::string msg = io_error_of([] { og::read_nifti(kData + "/bad/no_such_file.nii"); });
  EXPECT_NE(msg.find("no_such_file.nii"), std::string::npos) << msg;
}

TEST(NiftiReader, EveryBadNiftiInputOfTheTestDataIsRejectedWithItsWords) {
  const json e = load_json("bad/expected.json");
  int checked = 0;
  for (const auto& c : e["cases"]) {
    if (c["reader"] != "nifti") continue;
    std::vector<std::string> words;
    for (const auto& w : c["words"]) words.push_back(w.get<std::string>());
    expect_rejected(c["name"].get<std::string>(), words);
    ++checked;
  }
  EXPECT_GE(checked, 12);
}

}  // namespace
