// The DICOM reader against data written by pydicom (tests/tools/make_test_data.py) and pydicom's own
// test files: voxel values, geometry, series selection and the rejection of bad inputs.
#include <gtest/gtest.h>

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

std::vector<int16_t> read_raw(const std::string& path, size_t n) {
  std::vector<int16_t> v(n);
  std::ifstream f(path, std::ios::binary);
  f.read(reinterpret_cast<char*>(v.data()), std::streamsize(n * sizeof(int16_t)));
  EXPECT_TRUE(f.good()) << "cannot read " << n << " values from " << path;
  return v;
}

/// Dims exactly; spacing, origin and direction (row-major in the JSON) within tol.
void expect_geometry(const og::Volume& v, const json& e, double tol = 1e-6) {
  ASSERT_EQ(v.dims[0], e["dims"][0].get<int>());
  ASSERT_EQ(v.dims[1], e["dims"][1].get<int>());
  ASSERT_EQ(v.dims[2], e["dims"][2].get<int>());
  ASSERT_EQ(v.voxels.size(), v.voxel_count());
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(v.spacing_mm[a], e["spacing"][size_t(a)].get<double>(), tol) << "spacing " << a;
    EXPECT_NEAR(v.origin_mm[a], e["origin"][size_t(a)].get<double>(), tol * 10) << "origin " << a;
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(v.direction(a, c), e["direction"][size_t(a)][size_t(c)].get<double>(), tol)
          << "direction (" << a << ", " << c << ")";
  }
}

/// Number of voxels that differ, and the first difference as text.
std::string first_difference(const std::vector<int16_t>& got, const std::vector<int16_t>& want, size_t nx, size_t ny) {
  if (got.size() != want.size()) return "sizes differ: " + std::to_string(got.size()) + " vs " + std::to_string(want.size());
  size_t bad = 0, first = 0;
  for (size_t n = 0; n < got.size(); ++n)
    if (got[n] != want[n] && bad++ == 0) first = n;
  if (!bad) return "";
  return std::to_string(bad) + " voxels differ, first at (" + std::to_string(first % nx) + ", " +
         std::to_string(first / nx % ny) + ", " + std::to_string(first / (nx * ny)) + "): " +
         std::to_string(got[first]) + " vs " + std::to_string(want[first]);
}

void expect_contains(const std::string& message, const std::string& word) {
  EXPECT_NE(message.find(word), std::string::npos) << "\"" << word << "\" not in: " << message;
}

std::string bad(const std::string& name) { return kData + "/bad/" + name; }

/// read_dicom(path) fails with a message naming the path (or `names`) and containing each word.
void expect_rejected(const std::string& path, const std::vector<std::string>& words, const std::string& series = "") {
  SCOPED_TRACE(path);
  const std::string msg = io_error_of([&] { og::read_dicom(path, series); });
  expect_contains(msg, fs::path(path).filename().string());
  for (const auto& w : words) expect_contains(msg, w);
}

TEST(DicomReader, ReadsTheSampleSeriesVoxelIdenticalWithItsGeometry) {
  const json e = load_json("sample_dicom_expected.json");
  ASSERT_FALSE(e.empty());
  const og::Volume v = og::read_dicom(e["folder"].get<std::string>());
  expect_geometry(v, e);
  const auto want = read_raw(e["raw"].get<std::string>(), v.voxel_count());
  EXPECT_EQ(first_difference(v.voxels, want, size_t(v.dims[0]), size_t(v.dims[1])), "");
  int64_t sum = 0;
  for (int16_t x : v.voxels) sum += x;
  EXPECT_EQ(sum, e["sum"].get<int64_t>());
  EXPECT_EQ(*std::min_element(v.voxels.begin(), v.voxels.end()), e["min"].get<int>());
  EXPECT_EQ(*std::max_element(v.voxels.begin(), v.voxels.end()), e["max"].get<int>());
  for (const auto& [key, value] : e["voxels"].items()) {
    int i = 0, j = 0, k = 0;
    ASSERT_EQ(std::sscanf(key.c_str(), "%d,%d,%d", &i, &j, &k), 3);
    EXPECT_EQ(v.at(i, j, k), value.get<int>()) << "voxel " << key;
  }
}

TEST(DicomReader, FillsSeriesAndPatientMetadataOfTheSample) {
  const json e = load_json("sample_dicom_expected.json");
  ASSERT_FALSE(e.empty());
  const og::Volume v = og::read_dicom(e["folder"].get<std::string>());
  EXPECT_EQ(v.source_format, "dicom");
  EXPECT_EQ(v.modality, "CT");
  EXPECT_EQ(v.series_uid, e["series_uid"].get<std::string>());
  EXPECT_EQ(v.series_description, e["series_description"].get<std::string>());
  EXPECT_EQ(v.patient_name, e["patient_name"].get<std::string>());
  EXPECT_EQ(v.patient_id, e["patient_id"].get<std::string>());
}

TEST(DicomReader, ReadVolumeTakesAFolderAsADicomSeries) {
  const json e = load_json("sample_dicom_expected.json");
  ASSERT_FALSE(e.empty());
  const og::Volume v = og::read_volume(e["folder"].get<std::string>());
  EXPECT_EQ(v.source_format, "dicom");
  EXPECT_EQ(v.dims[2], e["dims"][2].get<int>());
}

TEST(DicomReader, ListsTheSampleAsOneSeriesIgnoringNonDicomFiles) {
  const json e = load_json("sample_dicom_expected.json");
  ASSERT_FALSE(e.empty());
  const auto series = og::list_dicom_series(e["folder"].get<std::string>());
  ASSERT_EQ(series.size(), 1u);
  EXPECT_EQ(series[0].series_uid, e["series_uid"].get<std::string>());
  EXPECT_EQ(series[0].image_count, e["image_count"].get<int>());
  EXPECT_EQ(series[0].modality, "CT");
  EXPECT_EQ(series[0].description, e["series_description"].get<std::string>());
}

TEST(DicomReader, PutsColumnsOnIAndRowsOnJOfAnObliqueSeries) {
  const json e = load_json("oblique_dicom_expected.json");
  ASSERT_FALSE(e.empty());
  const og::Volume v = og::read_dicom(e["folder"].get<std::string>());
  expect_geometry(v, e);
  EXPECT_EQ(first_difference(v.voxels, values_of(e["values"]), size_t(v.dims[0]), size_t(v.dims[1])), "");
  EXPECT_EQ(v.patient_id, "OG-OBLIQUE");
}

TEST(DicomReader, ReadsAnEnhancedMultiFrameFileSortingItsFrames) {
  const json e = load_json("oblique_dicom_expected.json");
  ASSERT_FALSE(e.empty());
  const og::Volume v = og::read_dicom(kData + "/enhanced_ct.dcm");
  expect_geometry(v, e);
  EXPECT_EQ(first_difference(v.voxels, values_of(e["values"]), size_t(v.dims[0]), size_t(v.dims[1])), "");
  EXPECT_EQ(v.modality, "CT");
}

TEST(DicomReader, MatchesPydicomHounsfieldValuesForCtSmall) {
  const json e = load_json("ct_small_expected.json");
  ASSERT_FALSE(e.empty());
  const og::Volume v = og::read_dicom(e["path"].get<std::string>());
  expect_geometry(v, e);
  EXPECT_EQ(first_difference(v.voxels, values_of(e["values"]), size_t(v.dims[0]), size_t(v.dims[1])), "");
  EXPECT_EQ(v.modality, "CT");
  EXPECT_EQ(v.series_uid, e["series_uid"].get<std::string>());
  EXPECT_EQ(v.patient_id, e["patient_id"].get<std::string>());
}

TEST(DicomReader, DecodesCompressedAndBigEndianFilesLikeTheirUncompressedTwin) {
  const json e = load_json("ct_small_expected.json");
  ASSERT_FALSE(e.empty());
  const json& mr = e["mr_small"];
  const auto want = values_of(mr["values"]);
  const og::Volume twin = og::read_dicom(mr["twin"].get<std::string>());
  expect_geometry(twin, mr);
  EXPECT_EQ(first_difference(twin.voxels, want, size_t(twin.dims[0]), size_t(twin.dims[1])), "");
  ASSERT_GE(mr["variants"].size(), 4u);
  for (const auto& variant : mr["variants"]) {
    const std::string path = variant["path"].get<std::string>();
    SCOPED_TRACE(path + " (" + variant["transfer_syntax_name"].get<std::string>() + ")");
    const og::Volume v = og::read_dicom(path);
    expect_geometry(v, mr);
    EXPECT_EQ(first_difference(v.voxels, want, size_t(v.dims[0]), size_t(v.dims[1])), "");
  }
}

TEST(DicomReader, ListsBothSeriesOfATwoSeriesFolder) {
  const json e = load_json("bad/expected.json");
  const auto& cases = e["cases"];
  const auto it = std::find_if(cases.begin(), cases.end(), [](const json& c) { return c["name"] == "two_series"; });
  ASSERT_NE(it, cases.end());
  const auto series = og::list_dicom_series(bad("two_series"));
  ASSERT_EQ(series.size(), 2u);
  for (const auto& want : (*it)["series"]) {
    const auto found = std::find_if(series.begin(), series.end(), [&](const og::DicomSeriesInfo& s) {
      return s.series_uid == want["series_uid"].get<std::string>();
    });
    ASSERT_NE(found, series.end()) << want["series_uid"];
    EXPECT_EQ(found->image_count, want["image_count"].get<int>());
    EXPECT_EQ(found->description, want["description"].get<std::string>());
    EXPECT_EQ(found->modality, "CT");
  }
}

TEST(DicomReader, ReadsTheSeriesChosenByUid) {
  const json e = load_json("bad/expected.json");
  const auto& cases = e["cases"];
  const auto it = std::find_if(cases.begin(), cases.end(), [](const json& c) { return c["name"] == "two_series"; });
  ASSERT_NE(it, cases.end());
  for (const auto& want : (*it)["series"]) {
    const og::Volume v = og::read_dicom(bad("two_series"), want["series_uid"].get<std::string>());
    EXPECT_EQ(v.series_uid, want["series_uid"].get<std::string>());
    EXPECT_EQ(v.dims[2], want["image_count"].get<int>());
    EXPECT_EQ(v.series_description, want["description"].get<std::string>());
    EXPECT_EQ(v.at(0, 0, 0), want["first_value"].get<int>());
  }
}

TEST(DicomReader, RefusesSeveralSeriesWithoutAChoiceListingEachWithItsImageCount) {
  const json e = load_json("bad/expected.json");
  const auto& cases = e["cases"];
  const auto it = std::find_if(cases.begin(), cases.end(), [](const json& c) { return c["name"] == "two_series"; });
  ASSERT_NE(it, cases.end());
  const std::string msg = io_error_of([] { og::read_dicom(bad("two_series")); });
  expect_contains(msg, "two_series");
  expect_contains(msg, "--series UID");
  expect_contains(msg, "2 image series");
  for (const auto& want : (*it)["series"]) {
    expect_contains(msg, want["series_uid"].get<std::string>() + " (" + std::to_string(want["image_count"].get<int>()) +
                             " images");
    expect_contains(msg, want["description"].get<std::string>());
  }
}

TEST(DicomReader, RefusesASeriesUidThatIsNotThere) {
  expect_rejected(bad("two_series"), {"no series with UID 1.2.3.4.5", "series"}, "1.2.3.4.5");
}

TEST(DicomReader, RefusesAFolderWithoutImages) { expect_rejected(bad("no_images"), {"no DICOM images"}); }

TEST(DicomReader, RefusesAMissingPath) { expect_rejected(bad("no_such_folder"), {"no such file or folder"}); }

TEST(DicomReader, RefusesGantryTiltGivingTheAngle) { expect_rejected(bad("gantry_tilt"), {"gantry tilt", "12.00 degrees"}); }

TEST(DicomReader, RefusesAMissingSliceNamingTheGap) {
  expect_rejected(bad("missing_slice"), {"inconsistent slice spacing", "3.000 mm", "1.500 mm", "IM0002.dcm", "IM0003.dcm"});
}

TEST(DicomReader, RefusesDuplicateSlicePositions) { expect_rejected(bad("duplicate_position"), {"duplicate slice position"}); }

TEST(DicomReader, RefusesMixedOrientation) { expect_rejected(bad("mixed_orientation"), {"mixed orientation", "IM0001.dcm"}); }

TEST(DicomReader, RefusesMixedImageSize) { expect_rejected(bad("mixed_size"), {"mixed image size", "5x4", "4x5"}); }

TEST(DicomReader, RefusesValuesOutsideTheInt16Range) { expect_rejected(bad("out_of_range"), {"int16 range", "102400"}); }

TEST(DicomReader, RefusesAnRgbImage) { expect_rejected(bad("rgb.dcm"), {"RGB", "grey-scale"}); }

TEST(DicomReader, NamesTheTruncatedFileOfASeries) { expect_rejected(bad("truncated_series"), {"CUT.dcm", "truncated"}); }

TEST(DicomReader, RefusesAFileTruncatedInItsPixelData) { expect_rejected(bad("truncated_pixels.dcm"), {"truncated"}); }

TEST(DicomReader, RefusesAFileTruncatedInItsHeader) { expect_rejected(bad("truncated_header.dcm"), {"truncated"}); }

TEST(DicomReader, EveryBadDicomInputOfTheTestDataIsRejectedWithItsWords) {
  const json e = load_json("bad/expected.json");
  int checked = 0;
  for (const auto& c : e["cases"]) {
    if (c["reader"] != "dicom" || c["name"] == "two_series") continue;
    std::vector<std::string> words;
    for (const auto& w : c["words"]) words.push_back(w.get<std::string>());
    expect_rejected(c["path"].get<std::string>(), words);
    ++checked;
  }
  EXPECT_GE(checked, 10);
}

}  // namespace
