// Chessboard calibration of the photo camera (OpenCV), and the camera model as JSON.
#include "nhp/calibration.h"

#include "engine/error.h"
#include "engine/file_io.h"

#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <limits>
#include <sstream>

namespace og::nhp {
namespace {

std::string number(double value) {
  std::ostringstream out;
  out.precision(17);
  out << value;
  return out.str();
}

std::string size_text(const Image& image) {
  return std::to_string(image.width).append(" x ").append(std::to_string(image.height));
}

/// The view as an 8-bit grey OpenCV image (copied).
cv::Mat grey_of(const Image& image) {
  cv::Mat rgba(image.height, image.width, CV_8UC4, const_cast<uint8_t*>(image.rgba.data()));
  cv::Mat grey;
  cv::cvtColor(rgba, grey, cv::COLOR_RGBA2GRAY);
  return grey;
}

/// The smallest distance between neighbouring corners of the detected grid (px).
double min_corner_spacing_px(const std::vector<cv::Point2f>& corners, int cols, int rows) {
  double spacing = std::numeric_limits<double>::infinity();
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const cv::Point2f p = corners[std::size_t(r * cols + c)];
      if (c + 1 < cols) spacing = std::min(spacing, double(cv::norm(corners[std::size_t(r * cols + c + 1)] - p)));
      if (r + 1 < rows) spacing = std::min(spacing, double(cv::norm(corners[std::size_t((r + 1) * cols + c)] - p)));
    }
  return spacing;
}

}  // namespace

CalibrationResult calibrate_chessboard(const std::vector<Image>& views, int inner_cols, int inner_rows, double square_mm) {
  if (inner_cols < 3 || inner_rows < 3)
    throw ArgumentError(std::string("calibrate_chessboard: the board needs at least 3 inner corners along each side (got ")
                            .append(std::to_string(inner_cols)).append(" x ").append(std::to_string(inner_rows)).append(")"));
  if (!std::isfinite(square_mm) || square_mm <= 0)
    throw ArgumentError(std::string("calibrate_chessboard: square_mm must be finite and positive (got ").append(number(square_mm)).append(")"));
  if (views.size() < 3)
    throw ArgumentError(std::string("calibrate_chessboard: at least 3 views are needed (got ").append(std::to_string(views.size())).append(")"));
  for (std::size_t i = 0; i < views.size(); ++i) {
    const Image& v = views[i];
    if (v.width <= 0 || v.height <= 0)
      throw ArgumentError(std::string("calibrate_chessboard: view ").append(std::to_string(i)).append(" is empty"));
    if (v.rgba.size() != std::size_t(v.width) * std::size_t(v.height) * 4)
      throw ArgumentError(std::string("calibrate_chessboard: view ").append(std::to_string(i)).append(" has ")
                              .append(std::to_string(v.rgba.size())).append(" bytes, not width * height * 4"));
    if (v.width != views[0].width || v.height != views[0].height)
      throw ArgumentError(std::string("calibrate_chessboard: views differ in size (view 0 is ").append(size_text(views[0]))
                              .append(" px, view ").append(std::to_string(i)).append(" is ").append(size_text(v)).append(" px)"));
  }

  const cv::Size pattern(inner_cols, inner_rows);
  std::vector<cv::Point3f> board;  // corners in the board plane, in findChessboardCorners' order (row by row)
  for (int r = 0; r < inner_rows; ++r)
    for (int c = 0; c < inner_cols; ++c) board.emplace_back(float(c * square_mm), float(r * square_mm), 0.0f);

  CalibrationResult result;
  std::vector<std::vector<cv::Point3f>> object_points;
  std::vector<std::vector<cv::Point2f>> image_points;
  for (std::size_t i = 0; i < views.size(); ++i) {
    const cv::Mat grey = grey_of(views[i]);
    std::vector<cv::Point2f> corners;
    const int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK;
    if (!cv::findChessboardCorners(grey, pattern, corners, flags) || corners.size() != board.size()) {
      ++result.views_skipped;
      continue;
    }
    // The search window must stay within one square, or it would pull in the neighbouring corners.
    const int half_window = std::clamp(int(0.35 * min_corner_spacing_px(corners, inner_cols, inner_rows)), 2, 11);
    cv::cornerSubPix(grey, corners, cv::Size(half_window, half_window), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-4));
    object_points.push_back(board);
    image_points.push_back(std::move(corners));
    result.used_view_indices.push_back(int(i));
  }
  result.views_used = int(image_points.size());
  if (result.views_used < 3)
    throw ArgumentError(std::string("calibrate_chessboard: the ").append(std::to_string(inner_cols)).append(" x ")
                            .append(std::to_string(inner_rows)).append(" board was found in ").append(std::to_string(result.views_used))
                            .append(" of ").append(std::to_string(views.size())).append(" views; at least 3 are needed"));

  // fx / fy is held at the initial matrix's ratio, 1: square pixels.
  cv::Mat K = cv::Mat::eye(3, 3, CV_64F), dist = cv::Mat::zeros(1, 5, CV_64F);
  std::vector<cv::Mat> rvecs, tvecs;
  cv::Mat std_intrinsics, std_extrinsics, per_view;
  const cv::Size image_size(views[0].width, views[0].height);
  const double rms = cv::calibrateCamera(object_points, image_points, image_size, K, dist, rvecs, tvecs, std_intrinsics,
                                         std_extrinsics, per_view, cv::CALIB_FIX_ASPECT_RATIO,
                                         cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, DBL_EPSILON));

  CameraModel& camera = result.camera;
  camera.width_px = views[0].width;
  camera.height_px = views[0].height;
  camera.f_px = 0.5 * (K.at<double>(0, 0) + K.at<double>(1, 1));
  camera.cx_px = K.at<double>(0, 2) + 0.5;  // OpenCV pixel centres are at integers, ours at +0.5
  camera.cy_px = K.at<double>(1, 2) + 0.5;
  for (int k = 0; k < 5; ++k) camera.distortion[std::size_t(k)] = dist.at<double>(0, k);
  result.rms_px = rms;
  for (int i = 0; i < per_view.rows * per_view.cols; ++i) result.per_view_rms_px.push_back(per_view.at<double>(i));
  try {
    camera.validate();
  } catch (const ArgumentError& e) {
    throw ArgumentError(std::string("calibrate_chessboard: the calibration is unusable (").append(e.what()).append(")"));
  }
  if (!std::isfinite(rms)) throw ArgumentError("calibrate_chessboard: the calibration did not converge (RMS is not finite)");
  return result;
}

void write_camera_json(const CameraModel& camera, const std::string& path) {
  camera.validate();
  const nlohmann::json j{{"width_px", camera.width_px}, {"height_px", camera.height_px}, {"f_px", camera.f_px},
                         {"cx_px", camera.cx_px},       {"cy_px", camera.cy_px},          {"distortion", camera.distortion}};
  write_file_atomic(path, j.dump(2).append("\n"));
}

CameraModel read_camera_json(const std::string& path) {
  const std::string text = read_whole_file(path);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {  // also out_of_range.406: a number beyond double
    throw IoError(path, std::string("malformed JSON (").append(e.what()).append(")"));
  }
  if (!j.is_object()) throw IoError(path, "the camera JSON must be an object");
  static const char* const kFields[] = {"width_px", "height_px", "f_px", "cx_px", "cy_px", "distortion"};
  for (const auto& item : j.items())
    if (std::find_if(std::begin(kFields), std::end(kFields), [&](const char* f) { return item.key() == f; }) == std::end(kFields))
      throw IoError(path, std::string("unknown field '").append(item.key()).append("'"));
  const auto field = [&](const char* name) -> const nlohmann::json& {
    const auto it = j.find(name);
    if (it == j.end()) throw IoError(path, std::string("missing field '").append(name).append("'"));
    return *it;
  };
  const auto integer = [&](const char* name) {
    const nlohmann::json& v = field(name);
    if (!v.is_number_integer()) throw IoError(path, std::string("field '").append(name).append("' must be an integer"));
    const auto value = v.get<long long>();
    if (value <= 0 || value > std::numeric_limits<int>::max())
      throw IoError(path, std::string("field '").append(name).append("' must be a positive int (got ").append(std::to_string(value)).append(")"));
    return int(value);
  };
  const auto real = [&](const nlohmann::json& v, const std::string& name) {
    if (!v.is_number()) throw IoError(path, std::string("field '").append(name).append("' must be a number"));
    return v.get<double>();
  };

  CameraModel camera;
  camera.width_px = integer("width_px");
  camera.height_px = integer("height_px");
  camera.f_px = real(field("f_px"), "f_px");
  camera.cx_px = real(field("cx_px"), "cx_px");
  camera.cy_px = real(field("cy_px"), "cy_px");
  const nlohmann::json& d = field("distortion");
  if (!d.is_array() || d.size() != 5) throw IoError(path, "field 'distortion' must be an array of 5 numbers (k1, k2, p1, p2, k3)");
  for (std::size_t k = 0; k < 5; ++k) camera.distortion[k] = real(d[k], std::string("distortion[").append(std::to_string(k)).append("]"));
  try {
    camera.validate();
  } catch (const ArgumentError& e) {
    throw IoError(path, e.what());  // names the field: "CameraModel.f_px must be ..."
  }
  return camera;
}

}  // namespace og::nhp
