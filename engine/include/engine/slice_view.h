#pragma once
// The geometry of a 2D slice view of a CT: which plane, where, how big, and the mapping between
// view pixels and the CT frame (LPS mm). Pure math; the renderer and the UI both use it.
//
// Display conventions (radiological for axial and coronal, cephalometric for sagittal):
//   axial    seen from the feet: screen right = patient left (+x), screen up = anterior (-y)
//   coronal  seen from the front: screen right = patient left (+x), screen up = superior (+z)
//   sagittal seen from the patient's right: screen right = anterior (-y), screen up = superior (+z)
#include <Eigen/Core>

namespace og {

enum class SliceAxis { Axial, Coronal, Sagittal };

struct SliceView {
  SliceAxis axis = SliceAxis::Axial;
  Eigen::Vector3f center_mm{0, 0, 0};   ///< the point at the centre of the view; the plane passes through it
  float height_mm = 250.0f;              ///< the field of view's height; the width follows the aspect
  float width_px = 256, height_px = 256;
  float window_hu = 2000.0f;             ///< window width
  float level_hu = 400.0f;               ///< window centre
  /// The axes the planes are given in, as columns in the CT frame (identity: the CT's own axes, as
  /// the display conventions above say). A case in its natural head position sets the NHP's axes
  /// here (CT-axis convention: x patient left, y posterior, z superior), so the slices are oblique
  /// in the CT and level in the NHP.
  Eigen::Matrix3f frame = Eigen::Matrix3f::Identity();

  bool operator==(const SliceView&) const = default;

  /// Unit vectors of screen right and screen up, and the plane normal (right x up), in LPS.
  Eigen::Vector3f right() const;
  Eigen::Vector3f up() const;
  Eigen::Vector3f normal() const;
  float mm_per_px() const { return height_mm / height_px; }
  /// Pixel (origin top-left, y down) to the CT frame, on the slice plane.
  Eigen::Vector3f to_world(float x_px, float y_px) const;
  /// CT-frame point to pixel (its distance from the plane is dropped).
  Eigen::Vector2f to_pixel(const Eigen::Vector3f& p_mm) const;
};

/// Window/level presets (HU).
struct WindowLevel {
  const char* name;
  float window_hu, level_hu;
};
inline constexpr WindowLevel kWindowPresets[] = {
    {"Bone", 2000.0f, 400.0f}, {"Soft tissue", 400.0f, 40.0f}, {"Brain", 80.0f, 40.0f}, {"Wide", 4000.0f, 1000.0f}};

}  // namespace og
