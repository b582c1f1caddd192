// The volume's byte format for the reader process (engine/volume.h): a round trip is exact; a
// short or inconsistent buffer is an error naming the source.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "engine/error.h"
#include "engine/volume.h"

namespace {

og::Volume small_volume() {
  og::Volume v;
  v.dims = {3, 2, 2};
  v.spacing_mm = {0.5, 0.75, 1.25};
  v.origin_mm = {-10, 20.5, 3};
  v.direction = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  v.modality = "CT";
  v.series_description = "Kopf \xc3\xa9";
  v.series_uid = "1.2.3";
  v.source_format = "dicom";
  v.patient_name = "Doe^J";
  v.patient_id = "007";
  for (int i = 0; i < 12; ++i) v.voxels.push_back(int16_t(i * 1000 - 3000));
  return v;
}

TEST(VolumeBytes, ARoundTripIsExact) {
  const og::Volume v = small_volume();
  const og::Volume b = og::volume_from_bytes(og::volume_to_bytes(v), "x");
  EXPECT_EQ(b.dims, v.dims);
  EXPECT_EQ(b.spacing_mm, v.spacing_mm);
  EXPECT_EQ(b.origin_mm, v.origin_mm);
  EXPECT_EQ(b.direction, v.direction);
  EXPECT_EQ(b.voxels, v.voxels);
  EXPECT_EQ(b.series_description, v.series_description);
  EXPECT_EQ(b.patient_id, v.patient_id);
}

TEST(VolumeBytes, AShortOrInconsistentBufferIsAnError) {
  const std::string bytes = og::volume_to_bytes(small_volume());
  for (std::size_t cut : {std::size_t(0), std::size_t(7), bytes.size() / 2, bytes.size() - 1})
    EXPECT_THROW(og::volume_from_bytes(bytes.substr(0, cut), "ct/"), og::IoError) << cut;
  og::Volume wrong = small_volume();
  wrong.voxels.pop_back();  // 11 voxels for 3 x 2 x 2
  try {
    og::volume_from_bytes(og::volume_to_bytes(wrong), "ct/");
    FAIL();
  } catch (const og::IoError& e) {
    EXPECT_EQ(e.path(), "ct/");
  }
}

}  // namespace
