#pragma once
// The frame conventions every module shares, defined once: the CT's anatomical axes and the head
// angles of a rotation between anatomical frames.
//
//   CT frame          DICOM patient LPS, mm: +x toward the patient's left, +y posterior, +z superior.
//   anatomical frame  +x toward the patient's right, +y anterior, +z superior (the frame a surgeon
//                     reads moves in). The CT's own anatomical axes are its axes renamed:
//                     p_anat = R_anat_lps() * p_ct with R_anat_lps() = diag(-1, -1, 1), a proper
//                     rotation (180 degrees about z). A natural-head-position frame is another
//                     anatomical frame, rotated from this one.
//   head angles       a rotation R between anatomical frames as R = Rz(yaw) * Rx(pitch) * Ry(roll),
//                     each right-handed about the anatomical axis:
//                       roll  about y (anterior, cant): positive tilts the top of the head toward
//                             the patient's right;
//                       pitch about x (right): positive raises the chin (anterior turns superior);
//                       yaw   about z (superior): positive turns the face toward the patient's left.
//                     Ranges: pitch in [-90, 90] deg, roll and yaw in (-180, 180] deg. Pitch is
//                     atan2(sin, cos) from R's entries, accurate at every angle (an asin of one
//                     entry loses digits near +-90 deg and needs clamping).
#include <Eigen/Core>
#include <numbers>

namespace og {

/// Degrees per radian, and radians per degree.
inline constexpr double kDegPerRad = 180.0 / std::numbers::pi;
inline constexpr double kRadPerDeg = std::numbers::pi / 180.0;
/// Degrees to radians.
constexpr double deg_to_rad(double deg) { return deg * kRadPerDeg; }
/// Radians to degrees.
constexpr double rad_to_deg(double rad) { return rad * kDegPerRad; }

/// diag(-1, -1, 1): CT (LPS) coordinates to the CT's own anatomical axes (x right, y anterior,
/// z superior). Its own inverse and transpose.
Eigen::Matrix3d R_anat_lps();

/// The view frame (engine/camera.h, Camera::view_frame: the axes the standard views are given in)
/// of an anatomical frame whose rotation from the CT is R_anat_ct: R_anat_ct^T * R_anat_lps(), so
/// that "frontal" faces the patient in that frame (the NHP's: as the photograph did).
Eigen::Matrix3d view_frame_of(const Eigen::Matrix3d& R_anat_ct);

/// Roll, pitch, yaw in degrees (header comment: order, signs, ranges).
struct HeadAngles {
  double roll_deg = 0, pitch_deg = 0, yaw_deg = 0;
};

/// Decomposes R = Rz(yaw) Rx(pitch) Ry(roll) (R must be a rotation).
HeadAngles decompose_head_angles(const Eigen::Matrix3d& R);
/// The inverse of decompose_head_angles(): Rz(yaw) Rx(pitch) Ry(roll).
Eigen::Matrix3d compose_head_angles(const HeadAngles& angles);

}  // namespace og
