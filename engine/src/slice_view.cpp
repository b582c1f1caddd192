#include "engine/slice_view.h"

#include <Eigen/Geometry>

namespace og {

Eigen::Vector3f SliceView::right() const {
  switch (axis) {
    case SliceAxis::Axial:
    case SliceAxis::Coronal: return frame * Eigen::Vector3f(1, 0, 0);
    case SliceAxis::Sagittal: return frame * Eigen::Vector3f(0, -1, 0);
  }
  return frame * Eigen::Vector3f(1, 0, 0);
}

Eigen::Vector3f SliceView::up() const {
  switch (axis) {
    case SliceAxis::Axial: return frame * Eigen::Vector3f(0, -1, 0);
    case SliceAxis::Coronal:
    case SliceAxis::Sagittal: return frame * Eigen::Vector3f(0, 0, 1);
  }
  return frame * Eigen::Vector3f(0, 0, 1);
}

Eigen::Vector3f SliceView::normal() const { return right().cross(up()); }

Eigen::Vector3f SliceView::to_world(float x_px, float y_px) const {
  const float s = mm_per_px();
  return center_mm + right() * ((x_px - 0.5f * width_px) * s) + up() * ((0.5f * height_px - y_px) * s);
}

Eigen::Vector2f SliceView::to_pixel(const Eigen::Vector3f& p_mm) const {
  const Eigen::Vector3f d = p_mm - center_mm;
  const float s = mm_per_px();
  return {0.5f * width_px + d.dot(right()) / s, 0.5f * height_px - d.dot(up()) / s};
}

}  // namespace og
