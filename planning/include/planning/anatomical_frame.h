#pragma once
// The anatomical frame of a case (engine/frames.h states the axes): what moves are given in and
// what the navigation plan's discrepancies are reported in.
#include <Eigen/Geometry>
#include <string>

namespace og::plan {

/// The anatomical frame of a case: T_anat_ct maps a CT-frame (LPS, mm) point to the anatomical
/// frame; a rotation only (possibly with an offset) and always right-handed.
struct AnatomicalFrame {
  Eigen::Isometry3d T_anat_ct = Eigen::Isometry3d::Identity();
  std::string source = "ct";  ///< "ct" (CT axes renamed) or "nhp"
};
/// The frame without NHP: x_anat = -x_ct, y_anat = -y_ct, z_anat = z_ct.
AnatomicalFrame ct_anatomical_frame();

}  // namespace og::plan
