// Chessboard calibration on synthetic photographs of a known camera, and the camera JSON file.
//
// The views are rendered backwards: every output sub-pixel (4 x 4 per pixel) is undistorted with
// cv::undistortPoints through the KNOWN camera, its ray is intersected with the board plane and the
// chessboard pattern is sampled there. Nothing of calibration.cpp is used to make them.
#include "../engine/test_support.h"

#include "engine/error.h"
#include "engine/parallel.h"
#include "nhp/calibration.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <array>
#include <cmath>
#include <string>
#include <vector>

namespace og::nhp {
namespace {

constexpr int kCols = 9, kRows = 6;     // inner corners
constexpr double kSquare_mm = 20.0;
constexpr double kMargin_mm = 30.0;     // white border around the squares
constexpr int kWidth_px = 1600, kHeight_px = 1200;

/// The camera the views are rendered through (camera.h convention: pixel centres at +0.5).
CameraModel true_camera() {
  CameraModel c;
  c.width_px = kWidth_px;
  c.height_px = kHeight_px;
  c.f_px = 2000;
  c.cx_px = 0.5 * kWidth_px + 12;
  c.cy_px = 0.5 * kHeight_px - 8;
  c.distortion = {-0.08, 0.01, 0, 0, 0};
  return c;
}

/// OpenCV's camera matrix of `c` (OpenCV pixel centres at integers).
cv::Matx33d K_cv(const CameraModel& c) { return {c.f_px, 0, c.cx_px - 0.5, 0, c.f_px, c.cy_px - 0.5, 0, 0, 1}; }

/// A board pose: rotation (applied x, then y, then z) and where the board centre appears
/// (undistorted, camera.h pixels) at which depth.
struct BoardPose {
  double rx_deg, ry_deg, rz_deg, u_px, v_px, z_mm;
};

struct Pose {
  Eigen::Matrix3d R_cam_board;
  Eigen::Vector3d t_cam_board;  ///< p_cam = R * p_board + t
};

/// Board frame: origin at the first inner corner, x along the rows of corners, y down the columns,
/// z = 0 on the board. Squares span [-sq, cols*sq] x [-sq, rows*sq].
Eigen::Vector3d board_centre_mm() { return {0.5 * (kCols - 1) * kSquare_mm, 0.5 * (kRows - 1) * kSquare_mm, 0}; }

Pose pose_of(const BoardPose& b, const CameraModel& cam) {
  constexpr double kDeg = M_PI / 180;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(b.rz_deg * kDeg, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(b.ry_deg * kDeg, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(b.rx_deg * kDeg, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  const Eigen::Vector3d centre_cam = b.z_mm * Eigen::Vector3d((b.u_px - cam.cx_px) / cam.f_px, (b.v_px - cam.cy_px) / cam.f_px, 1);
  return {R, centre_cam - R * board_centre_mm()};
}

/// Grey level of the board plane at board point (x, y) mm.
double pattern(double x_mm, double y_mm) {
  constexpr double kBlack = 30, kWhite = 220, kBackground = 110;
  const double lo_x = -kSquare_mm, hi_x = kCols * kSquare_mm, lo_y = -kSquare_mm, hi_y = kRows * kSquare_mm;
  if (x_mm < lo_x - kMargin_mm || x_mm >= hi_x + kMargin_mm || y_mm < lo_y - kMargin_mm || y_mm >= hi_y + kMargin_mm)
    return kBackground;
  if (x_mm < lo_x || x_mm >= hi_x || y_mm < lo_y || y_mm >= hi_y) return kWhite;
  const long i = long(std::floor(x_mm / kSquare_mm)), j = long(std::floor(y_mm / kSquare_mm));
  return ((i + j) % 2 == 0) ? kBlack : kWhite;  // the square right-below corner (0, 0) is black
}

/// Renders every pose through `cam` (4 x 4 samples per pixel), one undistortion per sample for all.
std::vector<Image> render(const std::vector<BoardPose>& poses, const CameraModel& cam) {
  constexpr int kSub = 4;
  std::vector<Pose> P;
  for (const auto& b : poses) P.push_back(pose_of(b, cam));
  std::vector<Image> views(poses.size());
  for (auto& v : views) {
    v.width = cam.width_px;
    v.height = cam.height_px;
    v.rgba.assign(std::size_t(v.width) * std::size_t(v.height) * 4, 255);
  }
  const cv::Matx33d K = K_cv(cam);
  const std::vector<double> dist(cam.distortion.begin(), cam.distortion.end());
  parallel_for(cam.height_px, 8, 0, [&](long y0, long y1) {
    std::vector<cv::Point2d> src, dst;
    std::vector<double> sum;
    for (long y = y0; y < y1; ++y) {
      src.clear();
      for (int sy = 0; sy < kSub; ++sy)
        for (int x = 0; x < cam.width_px; ++x)
          for (int sx = 0; sx < kSub; ++sx)  // camera.h sub-pixel centre, minus 0.5 for OpenCV
            src.emplace_back(x + (sx + 0.5) / kSub - 0.5, double(y) + (sy + 0.5) / kSub - 0.5);
      cv::undistortPoints(src, dst, K, dist, cv::noArray(), cv::noArray(),
                          cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-12));
      for (std::size_t p = 0; p < P.size(); ++p) {
        const Eigen::Matrix3d& R = P[p].R_cam_board;
        const Eigen::Vector3d& t = P[p].t_cam_board;
        const Eigen::Vector3d n = R.col(2);  // board normal in the camera frame
        sum.assign(std::size_t(cam.width_px), 0.0);
        for (std::size_t s = 0; s < dst.size(); ++s) {
          const Eigen::Vector3d d(dst[s].x, dst[s].y, 1);
          const double denom = n.dot(d), depth = n.dot(t) / denom;
          double grey = 110;
          if (std::abs(denom) > 1e-12 && depth > 0) {
            const Eigen::Vector3d q = R.transpose() * (depth * d - t);
            grey = pattern(q.x(), q.y());
          }
          sum[(s / kSub) % std::size_t(cam.width_px)] += grey;
        }
        uint8_t* row = views[p].rgba.data() + std::size_t(y) * std::size_t(cam.width_px) * 4;
        for (int x = 0; x < cam.width_px; ++x) {
          const auto g = uint8_t(std::lround(sum[std::size_t(x)] / (kSub * kSub)));
          row[4 * x] = row[4 * x + 1] = row[4 * x + 2] = g;
        }
      }
    }
  });
  return views;
}

/// Eight board poses that cover the image, tilted up to 35 degrees, and (last) one with the board
/// half out of the picture.
const std::vector<BoardPose>& poses() {
  static const std::vector<BoardPose> p{
      {0, 0, 0, 812, 592, 520},          {45, 0, 0, 700, 520, 600},       {-45, 0, 10, 900, 680, 600},
      {0, 45, -10, 480, 800, 600},       {0, -45, 5, 1120, 560, 600},     {30, 30, 30, 420, 340, 720},
      {-30, -30, -20, 1180, 850, 720},   {25, -30, 45, 1180, 360, 720},   {0, 0, 0, 1550, 592, 520}};
  return p;
}

/// The rendered views (made once per test program: they take a few seconds).
const std::vector<Image>& views() {
  static const std::vector<Image> v = render(poses(), true_camera());
  return v;
}

/// The inner corners of pose `i` projected through the true camera (cv::projectPoints), camera.h px.
std::vector<Eigen::Vector2d> true_corners_px(std::size_t i) {
  const CameraModel cam = true_camera();
  const Pose pose = pose_of(poses()[i], cam);
  std::vector<cv::Point3d> object;
  for (int r = 0; r < kRows; ++r)
    for (int c = 0; c < kCols; ++c) {
      const Eigen::Vector3d p = pose.R_cam_board * Eigen::Vector3d(c * kSquare_mm, r * kSquare_mm, 0) + pose.t_cam_board;
      object.emplace_back(p.x(), p.y(), p.z());
    }
  std::vector<cv::Point2d> image;
  const std::vector<double> dist(cam.distortion.begin(), cam.distortion.end());
  cv::projectPoints(object, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K_cv(cam), dist, image);
  std::vector<Eigen::Vector2d> out;
  for (const auto& q : image) out.emplace_back(q.x + 0.5, q.y + 0.5);
  return out;
}

TEST(NhpCalibration, PosesKeepTheWholeBoardInView) {
  // The test's own set-up: the board with its white margin lies inside the picture in the 8 poses.
  for (std::size_t i = 0; i + 1 < poses().size(); ++i)
    for (const auto& q : true_corners_px(i)) {
      EXPECT_GT(q.x(), 100) << "pose " << i;
      EXPECT_LT(q.x(), kWidth_px - 100) << "pose " << i;
      EXPECT_GT(q.y(), 100) << "pose " << i;
      EXPECT_LT(q.y(), kHeight_px - 100) << "pose " << i;
    }
}

TEST(NhpCalibration, RecoversTheKnownCamera) {
  const CameraModel truth = true_camera();
  const CalibrationResult r = calibrate_chessboard(views(), kCols, kRows, kSquare_mm);
  EXPECT_EQ(r.views_used, 8);
  EXPECT_EQ(r.views_skipped, 1);  // the board half out of the picture
  EXPECT_EQ(r.used_view_indices, (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7}));
  ASSERT_EQ(r.per_view_rms_px.size(), 8u);
  EXPECT_EQ(r.camera.width_px, kWidth_px);
  EXPECT_EQ(r.camera.height_px, kHeight_px);
  EXPECT_NEAR(r.camera.f_px, truth.f_px, 0.005 * truth.f_px);
  EXPECT_NEAR(r.camera.cx_px, truth.cx_px, 3.0);
  EXPECT_NEAR(r.camera.cy_px, truth.cy_px, 3.0);
  EXPECT_NEAR(r.camera.distortion[0], truth.distortion[0], 0.02);
  EXPECT_NEAR(r.camera.distortion[2], 0.0, 0.002);  // p1, p2: no tangential distortion
  EXPECT_NEAR(r.camera.distortion[3], 0.0, 0.002);
  EXPECT_LT(r.rms_px, 0.3);
  for (double e : r.per_view_rms_px) EXPECT_LT(e, 0.3);
  // The RMS over all corners is the corner-weighted mean square of the per-view RMS (equal counts).
  double mean_square = 0;
  for (double e : r.per_view_rms_px) mean_square += e * e / 8;
  EXPECT_NEAR(r.rms_px, std::sqrt(mean_square), 1e-6);

  // The distortion as a whole, where the corners give it data (k2 and k3 trade off beyond): the
  // calibrated lens moves points where the true one does, within the largest radius any corner of
  // the 8 views reaches (normalised coordinates mapped to distorted pixels through each model).
  double r_max = 0;
  for (std::size_t i = 0; i < 8; ++i)
    for (const auto& q : true_corners_px(i)) r_max = std::max(r_max, std::hypot(q.x() - truth.cx_px, q.y() - truth.cy_px));
  const std::vector<double> d_true(truth.distortion.begin(), truth.distortion.end());
  const std::vector<double> d_cal(r.camera.distortion.begin(), r.camera.distortion.end());
  const cv::Matx33d K_unit(truth.f_px, 0, 0, 0, truth.f_px, 0, 0, 0, 1);
  double worst_px = 0;
  for (double u = 0; u <= kWidth_px; u += 20)
    for (double v = 0; v <= kHeight_px; v += 20) {
      if (std::hypot(u - truth.cx_px, v - truth.cy_px) > r_max) continue;
      const std::vector<cv::Point3d> ray{{(u - truth.cx_px) / truth.f_px, (v - truth.cy_px) / truth.f_px, 1}};
      std::vector<cv::Point2d> a, b;
      cv::projectPoints(ray, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K_unit, d_true, a);
      cv::projectPoints(ray, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K_unit, d_cal, b);
      worst_px = std::max(worst_px, std::hypot(a[0].x - b[0].x, a[0].y - b[0].y));
    }
  EXPECT_LT(worst_px, 1.0);
  std::cout << "calibrated: f " << r.camera.f_px << " px, c (" << r.camera.cx_px << ", " << r.camera.cy_px << ") px, k "
            << r.camera.distortion[0] << " " << r.camera.distortion[1] << " " << r.camera.distortion[2] << " "
            << r.camera.distortion[3] << " " << r.camera.distortion[4] << ", rms " << r.rms_px
            << " px, distortion field max diff " << worst_px << " px within r " << r_max << " px\n";
}

TEST(NhpCalibration, SyntheticCornersWhereTheCameraProjectsThem) {
  // Checks the renderer and the +0.5 px convention: OpenCV's detected corners (+0.5) land on the
  // corners projected through the true camera.
  const Image& view = views()[3];
  cv::Mat rgba(view.height, view.width, CV_8UC4, const_cast<uint8_t*>(view.rgba.data())), grey;
  cv::cvtColor(rgba, grey, cv::COLOR_RGBA2GRAY);
  std::vector<cv::Point2f> found;
  ASSERT_TRUE(cv::findChessboardCorners(grey, cv::Size(kCols, kRows), found));
  cv::cornerSubPix(grey, found, cv::Size(11, 11), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-4));
  const auto truth = true_corners_px(3);
  ASSERT_EQ(found.size(), truth.size());
  // The order may start at either end of the board.
  const bool reversed = std::hypot(found[0].x + 0.5 - truth[0].x(), found[0].y + 0.5 - truth[0].y()) > 5;
  double worst = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const cv::Point2f f = found[reversed ? truth.size() - 1 - i : i];
    worst = std::max(worst, std::hypot(f.x + 0.5 - truth[i].x(), f.y + 0.5 - truth[i].y()));
  }
  EXPECT_LT(worst, 0.15);
}

TEST(NhpCalibration, TooFewViewsWithABoard) {
  const std::vector<Image> some{views()[0], views()[1], views()[8]};  // the last: board half out of view
  const std::string m = test::argument_error_of([&] { calibrate_chessboard(some, kCols, kRows, kSquare_mm); });
  EXPECT_NE(m.find("found in 2 of 3 views"), std::string::npos) << m;
  Image blank;
  blank.width = kWidth_px, blank.height = kHeight_px;
  blank.rgba.assign(std::size_t(kWidth_px) * kHeight_px * 4, 128);
  const std::string m2 = test::argument_error_of([&] { calibrate_chessboard({blank, blank, blank, blank}, kCols, kRows, kSquare_mm); });
  EXPECT_NE(m2.find("found in 0 of 4 views"), std::string::npos) << m2;
  // The wrong corner count is no board either.
  const std::string m3 = test::argument_error_of([&] {
    calibrate_chessboard({views()[0], views()[1], views()[2]}, kCols + 1, kRows, kSquare_mm);
  });
  EXPECT_NE(m3.find("found in 0 of 3 views"), std::string::npos) << m3;
}

TEST(NhpCalibration, NonsenseArguments) {
  Image small;
  small.width = 64, small.height = 48;
  small.rgba.assign(64 * 48 * 4, 128);
  const std::vector<Image> three{small, small, small};
  EXPECT_NE(test::argument_error_of([&] { calibrate_chessboard(three, 2, 6, 20); }).find("at least 3 inner corners"), std::string::npos);
  EXPECT_NE(test::argument_error_of([&] { calibrate_chessboard(three, 9, 0, 20); }).find("at least 3 inner corners"), std::string::npos);
  EXPECT_NE(test::argument_error_of([&] { calibrate_chessboard(three, 9, 6, 0); }).find("square_mm"), std::string::npos);
  EXPECT_NE(test::argument_error_of([&] { calibrate_chessboard(three, 9, 6, std::nan("")); }).find("square_mm"), std::string::npos);
  EXPECT_NE(test::argument_error_of([&] { calibrate_chessboard({small, small}, 9, 6, 20); }).find("at least 3 views"), std::string::npos);
  Image other = small;
  other.width = 48, other.height = 64;
  EXPECT_NE(test::argument_error_of([&] { calibrate_chessboard({small, small, other}, 9, 6, 20); })
                .find("views differ in size (view 0 is 64 x 48 px, view 2 is 48 x 64 px)"),
            std::string::npos);
  Image broken = small;
  broken.rgba.resize(10);
  EXPECT_NE(test::argument_error_of([&] { calibrate_chessboard({small, broken, small}, 9, 6, 20); }).find("view 1 has 10 bytes"),
            std::string::npos);
  EXPECT_NE(test::argument_error_of([&] { calibrate_chessboard({small, Image{}, small}, 9, 6, 20); }).find("view 1 is empty"),
            std::string::npos);
}

TEST(NhpCalibration, CameraJsonRoundTrip) {
  test::TempFolder dir;
  CameraModel c = true_camera();
  c.f_px = 2003.123456789012345;
  c.cx_px = 811.0000000000001;
  c.distortion = {-0.0812345678901234, 0.0101, 1e-5, -2.5e-4, 3.14159e-3};
  const std::string path = dir.file("camera.json");
  write_camera_json(c, path);
  const CameraModel back = read_camera_json(path);
  EXPECT_EQ(back.width_px, c.width_px);
  EXPECT_EQ(back.height_px, c.height_px);
  EXPECT_EQ(back.f_px, c.f_px);  // bit-exact: JSON numbers are written to round-trip
  EXPECT_EQ(back.cx_px, c.cx_px);
  EXPECT_EQ(back.cy_px, c.cy_px);
  EXPECT_EQ(back.distortion, c.distortion);
  // The file is plain JSON with the named fields (read by an independent parser).
  const nlohmann::json j = nlohmann::json::parse(test::read_bytes(path));
  EXPECT_EQ(j.at("width_px").get<int>(), 1600);
  EXPECT_EQ(j.at("distortion").size(), 5u);
  EXPECT_EQ(j.at("distortion")[4].get<double>(), 3.14159e-3);
  // Rewriting replaces the file whole and leaves no temporary file behind.
  c.f_px = 1999;
  write_camera_json(c, path);
  EXPECT_EQ(read_camera_json(path).f_px, 1999);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"camera.json"});
  // An invalid camera is refused before anything is written.
  CameraModel bad = c;
  bad.f_px = -1;
  EXPECT_THROW(write_camera_json(bad, dir.file("bad.json")), ArgumentError);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"camera.json"});
}

TEST(NhpCalibration, MalformedCameraJson) {
  test::TempFolder dir;
  const std::string good =
      R"({"width_px": 1600, "height_px": 1200, "f_px": 2000.5, "cx_px": 812, "cy_px": 592, "distortion": [-0.08, 0.01, 0, 0, 0]})";
  const std::string path = dir.file("camera.json");
  test::write_bytes(path, good);
  EXPECT_EQ(read_camera_json(path).f_px, 2000.5);
  const auto error_for = [&](const std::string& text) {
    test::write_bytes(path, text);
    return test::io_error_of([&] { read_camera_json(path); });
  };
  const auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    t.replace(t.find(from), from.size(), to);
    return t;
  };
  const auto expect_has = [&](const std::string& message, const std::string& part) {
    EXPECT_NE(message.find(part), std::string::npos) << message;
    EXPECT_EQ(message.rfind(path, 0), 0u) << message;  // starts with the path
  };
  expect_has(error_for("{\"width_px\": 1600,"), "malformed JSON");
  expect_has(error_for("[1, 2]"), "must be an object");
  expect_has(error_for(replaced("\"f_px\": 2000.5, ", "")), "missing field 'f_px'");
  expect_has(error_for(replaced("2000.5", "\"2000\"")), "field 'f_px' must be a number");
  expect_has(error_for(replaced("2000.5", "-3")), "f_px");
  expect_has(error_for(replaced("1600", "1600.5")), "field 'width_px' must be an integer");
  expect_has(error_for(replaced("1200", "0")), "field 'height_px' must be a positive int");
  expect_has(error_for(replaced("\"cx_px\": 812", "\"cx_px\": 5000")), "cx_px");
  expect_has(error_for(replaced(", 0, 0]", ", 0]")), "field 'distortion' must be an array of 5 numbers");
  expect_has(error_for(replaced("[-0.08,", "[null,")), "field 'distortion[0]' must be a number");
  expect_has(error_for(replaced("\"f_px\"", "\"fx_px\": 1, \"f_px\"")), "unknown field 'fx_px'");
  EXPECT_NE(test::io_error_of([&] { read_camera_json(dir.file("missing.json")); }).find("missing.json: cannot open"),
            std::string::npos);
}

}  // namespace
}  // namespace og::nhp
