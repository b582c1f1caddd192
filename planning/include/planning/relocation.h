#pragma once
// Bone relocation: rigid moves of a segment, given the way surgeons plan them (thesis §1.2,
// equations (1)-(5), Figure 1), and the landmark movement table that checks a plan against the
// conventional (paper) surgery plan. The derivation is in docs/relocation.md.
//
// Anatomical frame (the frame every move is expressed in): x = patient left -> right (toward the
// patient's right), y = posterior -> anterior, z = inferior -> superior, millimetres. Roll (cant)
// is rotation about y, pitch about x, yaw about z, right-handed, degrees. Without a natural head
// position (NHP) the anatomical frame is the CT frame with its axes renamed: CT is DICOM LPS, so
// x_anat = -x_ct, y_anat = -y_ct, z_anat = z_ct, same origin. With an NHP (nhp/) T_anat_ct is the
// NHP frame's transform instead.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "planning/anatomical_frame.h"

namespace og::plan {

enum class Axis { X, Y, Z };
enum class RotationKind { Roll, Pitch, Yaw };

/// Unit vector of an anatomical axis (in the anatomical frame).
Eigen::Vector3d axis_vector(Axis axis);
/// The anatomical axis a rotation is about: roll -> y, pitch -> x, yaw -> z.
Axis rotation_axis(RotationKind kind);
/// The axis a landmark-driven rotation displaces its target along when none is given:
/// roll -> z (cant corrected by raising/lowering one side), pitch -> z, yaw -> x (midline shift).
Axis default_displacement_axis(RotationKind kind);
const char* axis_word(Axis axis);          ///< "x", "y", "z"
const char* rotation_word(RotationKind k); ///< "roll", "pitch", "yaw"


/// A rigid move expressed in the anatomical frame, converted to the CT frame:
/// T_ct = T_anat_ct^-1 * T_anat * T_anat_ct.
Eigen::Isometry3d move_in_ct(const AnatomicalFrame& frame, const Eigen::Isometry3d& T_move_anat);

/// Rotation by angle_deg (right-handed) about the line through center (point) along axis (unit
/// or not; normalised), all in one frame. Throws og::ArgumentError for a zero or non-finite axis,
/// or a non-finite centre or angle.
Eigen::Isometry3d rotation_about(const Eigen::Vector3d& center, const Eigen::Vector3d& axis, double angle_deg);

/// Equations (1)-(5) generalised to 3D. The segment turns about the axis `a` through the rotation
/// centre R until the rotation target T has moved by D_mm along the displacement axis `d`; the
/// compensating translation C then brings T exactly to G = T + D_mm * d.
///   v = (T - R) - ((T - R).a) a          T's offset from the rotation axis
///   l = |v|                              radius of rotation (eq. 1 when T - R is perpendicular to a)
///   theta1 = asin((v.d) / l)             eq. 2,  theta2 = asin((v.d + D) / l)   eq. 3
///   theta = theta2 - theta1              eq. 4 (signed so that T's d-component grows by D)
///   C = G - (R + Rot(theta)(T - R))      eq. 5: along w = d x a only (T's a- and d- components
///                                        are already right)
/// theta takes the branch that keeps T on its side of the (d, a) plane (sign of v.w), which is also
/// the smallest turn that reaches the goal height: theta = sign(v.w) (theta2 - theta1).
struct LandmarkRotation {
  double angle_deg = 0;      ///< theta, right-handed about `a`
  double theta1_deg = 0, theta2_deg = 0;
  double radius_mm = 0;      ///< l
  Eigen::Vector3d compensation_mm{0, 0, 0};  ///< C (same frame as the inputs)
  Eigen::Vector3d displacement_unit{0, 0, 0};   ///< d as used: its part perpendicular to a, normalised
  Eigen::Vector3d compensation_unit{0, 0, 0};   ///< w = displacement_unit x a (C = c w for a scalar c)
  Eigen::Isometry3d T_move = Eigen::Isometry3d::Identity();  ///< p -> R + Rot(p - R) + C
};

/// Computes the rotation of eq. (1)-(5) (all vectors in one frame, normally the anatomical one).
/// `d` must not be parallel to `a`; only its component perpendicular to `a` is used (normalised).
/// Throws og::ArgumentError naming the problem when T lies on the rotation axis (l < 1e-6 mm),
/// when |v.d + D| > l (the target cannot move that far by turning about this centre), or when an
/// input is not finite.
LandmarkRotation landmark_driven_rotation(const Eigen::Vector3d& R, const Eigen::Vector3d& T,
                                          const Eigen::Vector3d& a, const Eigen::Vector3d& d, double D_mm);

/// One row of the landmark movement table (anatomical frame, mm).
struct LandmarkMovement {
  std::string name, segment;
  Eigen::Vector3d initial_ct_mm{0, 0, 0}, current_ct_mm{0, 0, 0};
  Eigen::Vector3d delta_anat_mm{0, 0, 0};  ///< current - initial, in the anatomical frame
  double distance_mm = 0;                  ///< |delta|
};

/// One row of a conventional plan table: the movement the paper plan asks of a landmark.
struct PlannedMovement {
  std::string name;
  Eigen::Vector3d delta_anat_mm{0, 0, 0};
};

/// Reads a plan table: CSV with a header line "landmark,dx,dy,dz" (mm, anatomical frame; column
/// order as in the header, extra columns ignored, '#' comment lines allowed). Throws og::IoError
/// naming the file and line when a row is malformed, a number is not finite or a name repeats.
std::vector<PlannedMovement> read_plan_table(const std::string& path);
std::vector<PlannedMovement> parse_plan_table(const std::string& text, const std::string& path_for_errors);

/// A landmark's movement against its planned one.
struct MovementDeviation {
  std::string name;
  bool planned = false;     ///< the table has a row for this landmark
  bool present = true;      ///< the case has this landmark (false: a table row without a landmark)
  Eigen::Vector3d actual_mm{0, 0, 0}, planned_mm{0, 0, 0}, deviation_mm{0, 0, 0};  ///< actual - planned
  double deviation_3d_mm = 0;
  bool over_tolerance = false;  ///< any component's |deviation| > tolerance
};

/// Compares the movements with the table (rows in the order of `movements`, then table rows with
/// no landmark). tolerance_mm applies to each of dx, dy, dz. Only rows both planned and present are
/// compared (deviation, over_tolerance); the others keep a zero deviation, their flags tell why.
/// Throws og::ArgumentError for a negative or non-finite tolerance or a name listed twice.
std::vector<MovementDeviation> compare_movements(const std::vector<LandmarkMovement>& movements,
                                                 const std::vector<PlannedMovement>& table, double tolerance_mm);

}  // namespace og::plan
