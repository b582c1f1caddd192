#pragma once
// The natural-head-position (NHP) frame from the photo camera's pose (thesis §2.3, §2.5).
//
// The camera is level with the horizon and faces the patient, so in the camera frame (x right,
// y down, z forward) the patient's right is -x_cam, anterior is -z_cam, superior is -y_cam. The
// NHP frame is anatomical: x toward the patient's right, y anterior, z superior, millimetres.
// The CT frame is DICOM LPS; its own anatomical axes are x_anat = -x_ct, y_anat = -y_ct,
// z_anat = z_ct.
//
// Head angles (engine/frames.h, the one convention): R_rel = R_nhp_ct * R_anat_lps()^T = R_nhp_anat
// is the orientation of the head's CT axes in the NHP (world) frame, decomposed as
// R_rel = Rz(yaw) * Rx(pitch) * Ry(roll) about the NHP axes.
#include <Eigen/Core>

#include "engine/frames.h"

namespace og::nhp {

using og::compose_head_angles;
using og::decompose_head_angles;
using og::HeadAngles;

/// M = R_nhp_cam: rows (-1,0,0), (0,0,-1), (0,-1,0); det +1.
Eigen::Matrix3d R_nhp_cam();
/// Rotation from CT (LPS) coordinates to NHP coordinates: R_nhp_cam() * R_cam_ct.
Eigen::Matrix3d R_nhp_ct(const Eigen::Matrix3d& R_cam_ct);
/// The head angles of a photo: decompose_head_angles(R_nhp_ct(R_cam_ct) * R_anat_lps()^T).
HeadAngles nhp_angles(const Eigen::Matrix3d& R_cam_ct);

}  // namespace og::nhp
