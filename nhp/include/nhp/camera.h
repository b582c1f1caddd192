#pragma once
// The photo camera: a pinhole with square pixels (thesis §2.2, equation (11)), optionally with the
// lens distortion of an OpenCV calibration.
//
// Frames: the camera frame has its origin at the centre of projection, +x to the right of the
// image, +y down the image, +z along the optical axis (into the scene), millimetres. A point
// p_cam projects to u_px = cx_px + f_px * x / z, v_px = cy_px + f_px * y / z (pixel centres at
// integer coordinates + 0.5 from the image's top-left corner: pixel (0,0) covers [0,1) x [0,1)).
#include <Eigen/Core>
#include <array>
#include <optional>
#include <string>

namespace og::nhp {

/// Focal length in pixels, equation (11): f_px = image_width_px * focal_mm / sensor_width_mm.
/// Throws og::ArgumentError naming the argument when one is not finite and positive.
double focal_length_px(double image_width_px, double focal_mm, double sensor_width_mm);

struct CameraModel {
  int width_px = 0, height_px = 0;
  double f_px = 0;                  ///< focal length in pixels (eq. 11)
  double cx_px = 0, cy_px = 0;      ///< principal point (the image centre unless calibrated)
  /// OpenCV distortion k1, k2, p1, p2, k3 (all zero = none).
  std::array<double, 5> distortion{0, 0, 0, 0, 0};

  /// The thesis's camera: principal point at the image centre (width/2, height/2).
  static CameraModel from_lens(int width_px, int height_px, double focal_mm, double sensor_width_mm);
  /// Projects a camera-frame point (mm, z > 0) to pixels (no distortion).
  Eigen::Vector2d project(const Eigen::Vector3d& p_cam_mm) const;
  /// Throws og::ArgumentError naming the field when the model is unusable.
  void validate() const;
};

/// The thesis's photo camera (§2.4): 3216 px wide images, 105 mm lens, 23.6 mm sensor (3:2 images,
/// 2136 px high).
inline constexpr int kThesisImageWidth_px = 3216;
inline constexpr int kThesisImageHeight_px = 2136;
inline constexpr double kThesisFocal_mm = 105.0;
inline constexpr double kThesisSensorWidth_mm = 23.6;

}  // namespace og::nhp
