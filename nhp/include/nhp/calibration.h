#pragma once
// Calibrating the photo camera from photographs of a flat chessboard (OpenCV: findChessboardCorners,
// cornerSubPix, calibrateCamera), and the camera model as a JSON file.
//
// Pixel coordinates follow camera.h (pixel centres at integer + 0.5); OpenCV puts them at integers,
// so the principal point OpenCV estimates is shifted by +0.5 px on the way out.
#include <string>
#include <vector>

#include "engine/image.h"
#include "nhp/camera.h"

namespace og::nhp {

struct CalibrationResult {
  CameraModel camera;                  ///< square pixels (fx = fy), distortion k1, k2, p1, p2, k3
  double rms_px = 0;                   ///< reprojection RMS over every corner of every view used
  int views_used = 0;                  ///< views in which the board was found
  int views_skipped = 0;               ///< views without a (complete) board
  std::vector<int> used_view_indices;  ///< index into `views` of each view used, ascending
  std::vector<double> per_view_rms_px; ///< reprojection RMS of each view used (same order)
};

/// Calibrates from photographs of a chessboard with inner_cols x inner_rows inner corners and
/// squares of square_mm. Views without the whole board are skipped and counted. Throws
/// og::ArgumentError naming the problem: fewer than 3 views with a board, views of different sizes,
/// an empty or malformed view, fewer than 3 inner corners along a side, square_mm not positive.
CalibrationResult calibrate_chessboard(const std::vector<Image>& views, int inner_cols, int inner_rows, double square_mm);

/// Writes the camera as JSON ({"width_px", "height_px", "f_px", "cx_px", "cy_px", "distortion":
/// [k1, k2, p1, p2, k3]}) atomically. Throws og::ArgumentError when the camera is invalid,
/// og::IoError when the file cannot be written.
void write_camera_json(const CameraModel& camera, const std::string& path);

/// Reads a camera written by write_camera_json. Strict: throws og::IoError(path, problem) naming the
/// field that is missing, of the wrong type, out of range, or unknown, or saying the JSON is malformed.
CameraModel read_camera_json(const std::string& path);

}  // namespace og::nhp
