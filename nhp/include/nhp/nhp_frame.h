#pragma once
// The natural-head-position (NHP) frame from the photo camera's pose (thesis §2.3, §2.5).
//
// The camera is level with the horizon and faces the patient, so in the camera frame (x right,
// y down, z forward) the patient's right is -x_cam, anterior is -z_cam, superior is -y_cam. The
// NHP frame is anatomical: x toward the patient's right, y anterior, z superior, millimetres.
// The CT frame is DICOM LPS; its own anatomical axes are x_anat = -x_ct, y_anat = -y_ct,
// z_anat = z_ct.
//
// Head angles: R_rel = R_nhp_ct * R_anat_ct^T = R_nhp_anat is the orientation of the head's CT
// axes in the NHP (world) frame, decomposed as R_rel = Rz(yaw) * Rx(pitch) * Ry(roll), every
// rotation right-handed about the NHP axis:
//   roll  about y (anterior, cant): positive tilts the top of the head toward the patient's right;
//   pitch about x (right):          positive raises the chin (anterior turns superior);
//   yaw   about z (superior):       positive turns the face toward the patient's left.
// Ranges: pitch in [-90, 90] deg, roll and yaw in (-180, 180] deg.
#include <Eigen/Core>

namespace og::nhp {

/// Roll, pitch, yaw in degrees (see the header comment for the order and signs).
struct HeadAngles {
  double roll_deg = 0, pitch_deg = 0, yaw_deg = 0;
};

/// M = R_nhp_cam: rows (-1,0,0), (0,0,-1), (0,-1,0); det +1.
Eigen::Matrix3d R_nhp_cam();
/// R_anat_ct = diag(-1, -1, 1): LPS to the CT's own anatomical axes (x right, y anterior, z up).
Eigen::Matrix3d R_anat_ct();
/// Rotation from CT (LPS) coordinates to NHP coordinates: R_nhp_cam() * R_cam_ct.
Eigen::Matrix3d R_nhp_ct(const Eigen::Matrix3d& R_cam_ct);
/// Decomposes R_rel = Rz(yaw) Rx(pitch) Ry(roll) (R_rel must be a rotation).
HeadAngles decompose_head_angles(const Eigen::Matrix3d& R_rel);
/// The inverse of decompose_head_angles(): Rz(yaw) Rx(pitch) Ry(roll).
Eigen::Matrix3d compose_head_angles(const HeadAngles& angles);
/// The head angles of a photo: decompose_head_angles(R_nhp_ct(R_cam_ct) * R_anat_ct()^T).
HeadAngles nhp_angles(const Eigen::Matrix3d& R_cam_ct);

}  // namespace og::nhp
