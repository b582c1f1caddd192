// Camera model (eq. 11), its validation, the distorted projection, and the EXIF lens reader.
#include "../engine/test_support.h"

#include "engine/error.h"
#include "nhp/camera.h"
#include "nhp/exif.h"
#include "nhp/posit.h"

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

#include <cstdint>
#include <string>

namespace og::nhp {
namespace {

TEST(NhpCamera, ThesisFocalLengthEq11) {
  // Thesis: f = 3216 px * 105 mm / 23.6 mm = 14308.47 px.
  EXPECT_NEAR(focal_length_px(kThesisImageWidth_px, kThesisFocal_mm, kThesisSensorWidth_mm), 14308.47, 0.005);
  const CameraModel c = CameraModel::from_lens(kThesisImageWidth_px, kThesisImageHeight_px, kThesisFocal_mm,
                                               kThesisSensorWidth_mm);
  EXPECT_NEAR(c.f_px, 337680.0 / 23.6, 1e-9);
  EXPECT_DOUBLE_EQ(c.cx_px, 1608.0);
  EXPECT_DOUBLE_EQ(c.cy_px, 1068.0);
  EXPECT_NO_THROW(c.validate());
}

TEST(NhpCamera, ProjectPinhole) {
  CameraModel c = CameraModel::from_lens(4000, 3000, 50, 36);  // f = 5555.55.. px
  const Eigen::Vector2d uv = c.project({100, -50, 2000});
  EXPECT_NEAR(uv.x(), 2000 + 4000.0 * 50 / 36 * 0.05, 1e-9);
  EXPECT_NEAR(uv.y(), 1500 - 4000.0 * 50 / 36 * 0.025, 1e-9);
  EXPECT_THROW(c.project({0, 0, -1}), ArgumentError);
}

TEST(NhpCamera, ErrorsNameTheField) {
  const auto message = [](auto&& f) {
    try {
      f();
    } catch (const ArgumentError& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  EXPECT_NE(message([] { focal_length_px(0, 105, 23.6); }).find("image_width_px"), std::string::npos);
  EXPECT_NE(message([] { focal_length_px(3216, -1, 23.6); }).find("focal_mm"), std::string::npos);
  EXPECT_NE(message([] { focal_length_px(3216, 105, std::nan("")); }).find("sensor_width_mm"), std::string::npos);
  EXPECT_NE(message([] { CameraModel::from_lens(0, 10, 105, 23.6); }).find("width_px"), std::string::npos);
  CameraModel good = CameraModel::from_lens(3216, 2136, 105, 23.6);
  CameraModel c = good;
  c.f_px = 0;
  EXPECT_NE(message([&] { c.validate(); }).find("f_px"), std::string::npos);
  c = good;
  c.height_px = -1;
  EXPECT_NE(message([&] { c.validate(); }).find("height_px"), std::string::npos);
  c = good;
  c.cx_px = 5000;
  EXPECT_NE(message([&] { c.validate(); }).find("cx_px"), std::string::npos);
  c = good;
  c.cy_px = std::nan("");
  EXPECT_NE(message([&] { c.validate(); }).find("cy_px"), std::string::npos);
  c = good;
  c.distortion[3] = std::numeric_limits<double>::infinity();
  EXPECT_NE(message([&] { c.validate(); }).find("distortion[3]"), std::string::npos);
}

TEST(NhpCamera, DistortedProjectionMatchesOpenCV) {
  CameraModel c = CameraModel::from_lens(3216, 2136, 105, 23.6);
  c.distortion = {0.08, -0.3, 0.001, -0.002, 0.5};
  const cv::Mat K = (cv::Mat_<double>(3, 3) << c.f_px, 0, c.cx_px, 0, c.f_px, c.cy_px, 0, 0, 1);
  const cv::Mat D = (cv::Mat_<double>(1, 5) << 0.08, -0.3, 0.001, -0.002, 0.5);
  std::vector<cv::Point3d> pts{{50, -40, 1000}, {-60, 30, 950}, {0, 0, 1100}, {55, 45, 1020}};
  std::vector<cv::Point2d> ref;
  cv::projectPoints(pts, cv::Mat::zeros(3, 1, CV_64F), cv::Mat::zeros(3, 1, CV_64F), K, D, ref);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector2d uv = project_distorted(c, {pts[i].x, pts[i].y, pts[i].z});
    EXPECT_NEAR(uv.x(), ref[i].x, 1e-7);
    EXPECT_NEAR(uv.y(), ref[i].y, 1e-7);
  }
}

// ---- EXIF: a minimal JPEG (SOI, APP1 "Exif", EOI) with a hand-built TIFF block. ----

struct Tiff {
  bool big_endian = true;
  std::string bytes;
  void u16(unsigned v) {
    const char a = char(v >> 8 & 0xFF), b = char(v & 0xFF);
    bytes += big_endian ? std::string{a, b} : std::string{b, a};
  }
  void u32(std::uint32_t v) {
    if (big_endian) {
      u16(v >> 16);
      u16(v & 0xFFFF);
    } else {
      u16(v & 0xFFFF);
      u16(v >> 16);
    }
  }
  void entry(unsigned tag, unsigned type, std::uint32_t count, std::uint32_t value, bool short_value = false) {
    u16(tag);
    u16(type);
    u32(count);
    if (short_value) {  // a SHORT is left-justified in the 4-byte value field
      u16(value);
      u16(0);
    } else {
      u32(value);
    }
  }
};

/// JPEG bytes whose EXIF says: FocalLength = focal_num/focal_den, PixelXDimension = width,
/// FocalPlaneXResolution = res_num/res_den per `unit`.
std::string exif_jpeg(bool big_endian, std::uint32_t focal_num, std::uint32_t focal_den, std::uint32_t width,
                      std::uint32_t res_num, std::uint32_t res_den, unsigned unit) {
  Tiff t;
  t.big_endian = big_endian;
  t.bytes = big_endian ? "MM" : "II";
  t.u16(42);
  t.u32(8);                              // IFD0 at 8
  t.u16(1);                              // IFD0: one entry
  t.entry(0x8769, 4, 1, 26);             // ExifIFDPointer -> 8 + 2 + 12 + 4 = 26
  t.u32(0);                              // no IFD1
  t.u16(4);                              // Exif IFD: 4 entries, 26 + 2 + 48 + 4 = 80 -> data
  t.entry(0x920A, 5, 1, 80);             // FocalLength RATIONAL at 80
  t.entry(0xA002, 4, 1, width);          // PixelXDimension LONG
  t.entry(0xA20E, 5, 1, 88);             // FocalPlaneXResolution RATIONAL at 88
  t.entry(0xA210, 3, 1, unit, true);     // FocalPlaneResolutionUnit SHORT
  t.u32(0);
  t.u32(focal_num);
  t.u32(focal_den);
  t.u32(res_num);
  t.u32(res_den);
  EXPECT_EQ(t.bytes.size(), 96u);
  const std::string payload = std::string("Exif\0\0", 6) + t.bytes;
  const std::size_t length = payload.size() + 2;
  std::string jpeg = "\xFF\xD8\xFF\xE1";
  jpeg += char(length >> 8);
  jpeg += char(length & 0xFF);
  jpeg += payload;
  jpeg += "\xFF\xD9";
  return jpeg;
}

TEST(NhpExif, ReadsFocalAndSensorWidthBigEndianCm) {
  test::TempFolder dir;
  const std::string path = dir.file("thesis.jpg");
  // 3216 px over 23.6 mm = 2.36 cm: 321600/236 px per cm.
  test::write_bytes(path, exif_jpeg(true, 105, 1, 3216, 321600, 236, 3));
  const auto lens = read_exif_lens(path);
  ASSERT_TRUE(lens.has_value());
  EXPECT_DOUBLE_EQ(lens->focal_mm, 105.0);
  ASSERT_TRUE(lens->image_width_px.has_value());
  EXPECT_EQ(*lens->image_width_px, 3216);
  ASSERT_TRUE(lens->focal_plane_px_per_mm.has_value());
  EXPECT_NEAR(*lens->focal_plane_px_per_mm, 3216 / 23.6, 1e-9);
  ASSERT_TRUE(lens->sensor_width_mm.has_value());
  EXPECT_NEAR(*lens->sensor_width_mm, 23.6, 1e-9);
  EXPECT_NEAR(focal_length_px(*lens->image_width_px, lens->focal_mm, *lens->sensor_width_mm), 14308.47, 0.005);
}

TEST(NhpExif, ReadsLittleEndianInch) {
  test::TempFolder dir;
  const std::string path = dir.file("le.jpg");
  // 6000 px over 35.9 mm; 45/2 mm lens; px per inch = 6000 * 25.4 / 35.9 = 1524000/359.
  test::write_bytes(path, exif_jpeg(false, 45, 2, 6000, 1524000, 359, 2));
  const auto lens = read_exif_lens(path);
  ASSERT_TRUE(lens.has_value());
  EXPECT_DOUBLE_EQ(lens->focal_mm, 22.5);
  ASSERT_TRUE(lens->sensor_width_mm.has_value());
  EXPECT_NEAR(*lens->sensor_width_mm, 35.9, 1e-9);
}

TEST(NhpExif, UnknownUnitLeavesSensorEmpty) {
  test::TempFolder dir;
  const std::string path = dir.file("unit.jpg");
  test::write_bytes(path, exif_jpeg(true, 105, 1, 3216, 1000, 1, 9));
  const auto lens = read_exif_lens(path);
  ASSERT_TRUE(lens.has_value());
  EXPECT_DOUBLE_EQ(lens->focal_mm, 105.0);
  EXPECT_FALSE(lens->focal_plane_px_per_mm.has_value());
  EXPECT_FALSE(lens->sensor_width_mm.has_value());
}

TEST(NhpExif, NoExifAndMissingFile) {
  test::TempFolder dir;
  const std::string path = dir.file("plain.jpg");
  test::write_bytes(path, std::string("\xFF\xD8\xFF\xD9"));
  EXPECT_FALSE(read_exif_lens(path).has_value());
  EXPECT_THROW(read_exif_lens(dir.file("missing.jpg")), IoError);
}

}  // namespace
}  // namespace og::nhp
