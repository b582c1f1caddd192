// og::Camera: an orbit camera in the CT frame (patient LPS, mm).
//
// Conventions used throughout this file:
//   rotation = R_world_camera. Its columns are the camera axes in the world frame:
//     col 0 = right(), col 1 = up(), col 2 = -forward() (the camera looks along its -z).
//   eye = target - distance * forward.
//   Pixels: origin top-left, x right, y down, a pixel i spans [i, i+1) so its centre is i + 0.5.
//   NDC: x, y in [-1, 1] (y up), depth in [-1, 1] (OpenGL).
//
// Orthographic views: the view height at every depth is the perspective one at the target
// (2 * distance * tan(fov/2)), so switching projection keeps the target's framing. Because an
// orthographic camera may be zoomed in until its eye lies inside the scene, orthographic rays (and
// the orthographic near plane) start at a stand-off plane at least kOrthoStandoffMm in front of
// the target, so everything around the target stays visible and pickable.
#include "engine/camera.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <string>

#include "engine/error.h"

namespace og {

namespace {

constexpr float kMinDistanceMm = 1.0f;
constexpr float kMaxDistanceMm = 1e5f;
/// Orthographic rays start at least this far in front of the target (see the file comment).
constexpr float kOrthoStandoffMm = 1000.0f;
/// Margin fit() leaves around the bounding sphere (fraction of its radius).
constexpr float kFitMargin = 1.05f;

float deg_to_rad(float deg) { return deg * std::numbers::pi_v<float> / 180.0f; }

float tan_half_fov(float fov_y_deg) {
  const float fov = std::clamp(fov_y_deg, 1e-3f, 179.0f);
  return std::tan(0.5f * deg_to_rad(fov));
}

/// R_world_camera from the camera's right and up axes expressed in the world frame.
Eigen::Quaternionf rotation_from_axes(const Eigen::Vector3f& right, const Eigen::Vector3f& up) {
  Eigen::Matrix3f r;
  r.col(0) = right;
  r.col(1) = up;
  r.col(2) = right.cross(up);  // = -forward
  return Eigen::Quaternionf(r).normalized();
}

struct ViewName {
  StandardView view;
  const char* name;
};
constexpr ViewName kViewNames[] = {
    {StandardView::Frontal, "frontal"},          {StandardView::Posterior, "posterior"},
    {StandardView::LateralLeft, "lateral-left"}, {StandardView::LateralRight, "lateral-right"},
    {StandardView::Top, "top"},                  {StandardView::Bottom, "bottom"},
};

void check_viewport(float width_px, float height_px) {
  if (!(width_px > 0.0f) || !(height_px > 0.0f) || !std::isfinite(width_px) || !std::isfinite(height_px))
    throw ArgumentError("camera: viewport must be positive, got " + std::to_string(width_px) + " x " +
                        std::to_string(height_px) + " px");
}

}  // namespace

bool parse_standard_view(const char* name, StandardView& out) {
  if (name == nullptr) return false;
  for (const ViewName& v : kViewNames) {
    if (std::strcmp(name, v.name) == 0) {
      out = v.view;
      return true;
    }
  }
  return false;
}

const char* standard_view_name(StandardView v) {
  for (const ViewName& n : kViewNames)
    if (n.view == v) return n.name;
  return "unknown";
}

Eigen::Vector3f Camera::forward() const { return -(rotation.normalized() * Eigen::Vector3f::UnitZ()); }
Eigen::Vector3f Camera::up() const { return rotation.normalized() * Eigen::Vector3f::UnitY(); }
Eigen::Vector3f Camera::right() const { return rotation.normalized() * Eigen::Vector3f::UnitX(); }
Eigen::Vector3f Camera::eye_mm() const { return target_mm - distance_mm * forward(); }

Eigen::Matrix4f Camera::view() const {
  const Eigen::Matrix3f r_wc = rotation.normalized().toRotationMatrix();
  const Eigen::Matrix3f r_cw = r_wc.transpose();
  Eigen::Matrix4f v = Eigen::Matrix4f::Identity();
  v.topLeftCorner<3, 3>() = r_cw;
  v.topRightCorner<3, 1>() = -(r_cw * eye_mm());
  return v;
}

void Camera::set_pinhole(const PinholeIntrinsics& k, const Eigen::Matrix3d& R_cam_world,
                         const Eigen::Vector3d& t_cam_world_mm) {
  if (!(k.f_px > 0.0) || !std::isfinite(k.f_px) || k.width_px < 1 || k.height_px < 1 || !std::isfinite(k.cx_px) ||
      !std::isfinite(k.cy_px))
    throw ArgumentError("camera: pinhole needs f_px > 0 and a positive image size");
  if (!R_cam_world.allFinite() || !t_cam_world_mm.allFinite() ||
      (R_cam_world * R_cam_world.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
      R_cam_world.determinant() < 0)
    throw ArgumentError("camera: pinhole pose must be a finite rotation and translation");
  // OpenGL camera axes = vision axes with y and z negated: R_world_gl = R_cam_world^T diag(1, -1, -1).
  Eigen::Matrix3d r_wg = R_cam_world.transpose();
  r_wg.col(1) = -r_wg.col(1);
  r_wg.col(2) = -r_wg.col(2);
  rotation = Eigen::Quaternionf(Eigen::Quaterniond(r_wg).normalized().cast<float>());
  const Eigen::Vector3d eye = -(R_cam_world.transpose() * t_cam_world_mm);
  target_mm = (eye + double(distance_mm) * R_cam_world.row(2).transpose()).cast<float>();
  orthographic = false;
  pinhole = k;
}

Eigen::Matrix4f Camera::projection(float aspect, float scene_radius_mm) const {
  if (!(aspect > 0.0f) || !std::isfinite(aspect))
    throw ArgumentError("camera: aspect must be positive, got " + std::to_string(aspect));
  const float r = std::isfinite(scene_radius_mm) ? std::max(scene_radius_mm, 1.0f) : 1.0f;
  const float d = distance_mm;
  const float t = tan_half_fov(fov_y_deg);
  // The scene is taken as a sphere of radius r around the target; twice that is the depth margin.
  const float far_mm = d + 2.0f * r;
  Eigen::Matrix4f p = Eigen::Matrix4f::Zero();
  if (pinhole) {
    // x_ndc = 2 u / W - 1 with u = cx + f x / z (z = -z_gl); y_ndc = 1 - 2 v / H (rows go down).
    const PinholeIntrinsics& k = *pinhole;
    const double w = k.width_px, h = k.height_px;
    const float near_mm = std::max({d - 2.0f * r, 0.1f, far_mm * 1e-4f});
    p(0, 0) = float(2.0 * k.f_px / w);
    p(0, 2) = float(1.0 - 2.0 * k.cx_px / w);
    p(1, 1) = float(2.0 * k.f_px / h);
    p(1, 2) = float(2.0 * k.cy_px / h - 1.0);
    p(2, 2) = -(far_mm + near_mm) / (far_mm - near_mm);
    p(2, 3) = -2.0f * far_mm * near_mm / (far_mm - near_mm);
    p(3, 2) = -1.0f;
    return p;
  }
  if (orthographic) {
    // Near plane at the ray stand-off (or further back if the scene is larger); may lie behind the eye.
    const float near_mm = d - std::max({d, kOrthoStandoffMm, 2.0f * r});
    const float half_h = d * t;
    const float half_w = half_h * aspect;
    p(0, 0) = 1.0f / half_w;
    p(1, 1) = 1.0f / half_h;
    p(2, 2) = -2.0f / (far_mm - near_mm);
    p(2, 3) = -(far_mm + near_mm) / (far_mm - near_mm);
    p(3, 3) = 1.0f;
  } else {
    // Near plane in front of the scene sphere, but never at or behind the eye, and never so close
    // that the depth ratio far/near exceeds ~1e4 (24-bit depth keeps its precision).
    const float near_mm = std::max({d - 2.0f * r, 0.1f, far_mm * 1e-4f});
    p(0, 0) = 1.0f / (t * aspect);
    p(1, 1) = 1.0f / t;
    p(2, 2) = -(far_mm + near_mm) / (far_mm - near_mm);
    p(2, 3) = -2.0f * far_mm * near_mm / (far_mm - near_mm);
    p(3, 2) = -1.0f;
  }
  return p;
}

void Camera::orbit(float dx_px, float dy_px, float deg_per_px) {
  // Dragging right turns the scene to the right (the camera goes left about its up axis); dragging
  // down brings the top of the scene towards the viewer (the camera goes up about its right axis).
  const float yaw = -deg_to_rad(dx_px * deg_per_px);
  const float pitch = -deg_to_rad(dy_px * deg_per_px);
  if (!std::isfinite(yaw) || !std::isfinite(pitch)) return;
  // Both axes are the camera's own (local y, then the local x after the yaw): post-multiplying.
  rotation = (rotation.normalized() * Eigen::Quaternionf(Eigen::AngleAxisf(yaw, Eigen::Vector3f::UnitY())) *
              Eigen::Quaternionf(Eigen::AngleAxisf(pitch, Eigen::Vector3f::UnitX())))
                 .normalized();
}

void Camera::pan(float dx_px, float dy_px, float viewport_height_px) {
  if (!(viewport_height_px > 0.0f)) return;
  // World size of one pixel in the plane through the target (the same for both projections).
  const float mm_per_px = 2.0f * distance_mm * tan_half_fov(fov_y_deg) / viewport_height_px;
  const Eigen::Vector3f delta = (-dx_px * right() + dy_px * up()) * mm_per_px;
  if (delta.allFinite()) target_mm += delta;
}

void Camera::zoom(float factor) {
  if (!(factor > 0.0f) || !std::isfinite(factor))
    throw ArgumentError("camera: zoom factor must be positive and finite, got " + std::to_string(factor));
  distance_mm = std::clamp(distance_mm * factor, kMinDistanceMm, kMaxDistanceMm);
}

void Camera::zoom_at(float factor, float x_px, float y_px, float width_px, float height_px) {
  const float before = distance_mm;
  zoom(factor);
  if (!(width_px > 0.0f) || !(height_px > 0.0f)) return;
  // The cursor's point in the target plane lies (dx, dy) px from the centre, mm_per_px apart; the
  // plane's scale follows the distance, so the target moves by (1 - ratio) of that offset.
  const float mm_per_px = 2.0f * before * tan_half_fov(fov_y_deg) / height_px;
  const float ratio = distance_mm / before;
  const Eigen::Vector3f offset = ((x_px - 0.5f * width_px) * right() + (0.5f * height_px - y_px) * up()) * mm_per_px;
  if (offset.allFinite()) target_mm += (1.0f - ratio) * offset;
}

void Camera::set_view(StandardView v) {
  const Eigen::Vector3f x = view_frame.col(0), y = view_frame.col(1), z = view_frame.col(2);
  // (screen right, screen up) in the world frame; forward = up x right.
  switch (v) {
    case StandardView::Frontal:      rotation = rotation_from_axes(x, z); break;    // looks +y
    case StandardView::Posterior:    rotation = rotation_from_axes(-x, z); break;   // looks -y
    case StandardView::LateralLeft:  rotation = rotation_from_axes(y, z); break;    // looks -x
    case StandardView::LateralRight: rotation = rotation_from_axes(-y, z); break;   // looks +x
    case StandardView::Top:          rotation = rotation_from_axes(-x, -y); break;  // looks -z
    case StandardView::Bottom:       rotation = rotation_from_axes(x, -y); break;   // looks +z
  }
}

void Camera::fit(const Box3& box, float aspect) {
  if (!box.valid() || !box.min_mm.allFinite() || !box.max_mm.allFinite())
    throw ArgumentError("camera: cannot fit an empty or non-finite box");
  if (!(aspect > 0.0f) || !std::isfinite(aspect))
    throw ArgumentError("camera: aspect must be positive, got " + std::to_string(aspect));
  target_mm = box.center();
  const float r = std::max(box.radius(), 0.5f) * kFitMargin;
  const float t_y = tan_half_fov(fov_y_deg);
  const float t_min = t_y * std::min(1.0f, aspect);  // the narrower of the two half-angles
  float d;
  if (orthographic) {
    d = r / t_min;  // half of the narrower view side = r
  } else {
    // The sphere is tangent to the narrower of the view cone's sides: d = r / sin(half angle).
    const float half = std::atan(t_min);
    d = r / std::sin(half);
  }
  distance_mm = std::clamp(d, kMinDistanceMm, kMaxDistanceMm);
}

Ray Camera::screen_ray(float x_px, float y_px, float width_px, float height_px) const {
  check_viewport(width_px, height_px);
  const float aspect = width_px / height_px;
  const float ndc_x = 2.0f * x_px / width_px - 1.0f;
  const float ndc_y = 1.0f - 2.0f * y_px / height_px;
  const float t = tan_half_fov(fov_y_deg);
  const Eigen::Matrix3f r_wc = rotation.normalized().toRotationMatrix();
  Ray ray;
  if (pinhole) {
    const PinholeIntrinsics& k = *pinhole;
    const double u = double(x_px) * k.width_px / width_px, v = double(y_px) * k.height_px / height_px;
    const Eigen::Vector3f dir_c(float((u - k.cx_px) / k.f_px), -float((v - k.cy_px) / k.f_px), -1.0f);
    ray.origin_mm = eye_mm();
    ray.direction = (r_wc * dir_c).normalized();
    return ray;
  }
  if (orthographic) {
    const float half_h = distance_mm * t;
    const float standoff = std::max(distance_mm, kOrthoStandoffMm);
    const Eigen::Vector3f offset_c(ndc_x * half_h * aspect, ndc_y * half_h, 0.0f);
    ray.direction = -r_wc.col(2);
    ray.origin_mm = target_mm + r_wc * offset_c - standoff * ray.direction;
  } else {
    const Eigen::Vector3f dir_c(ndc_x * t * aspect, ndc_y * t, -1.0f);
    ray.origin_mm = eye_mm();
    ray.direction = (r_wc * dir_c).normalized();
  }
  return ray;
}

bool Camera::project(const Eigen::Vector3f& p_mm, float width_px, float height_px, Eigen::Vector2f& out_px) const {
  check_viewport(width_px, height_px);
  const float aspect = width_px / height_px;
  const float t = tan_half_fov(fov_y_deg);
  const Eigen::Matrix3f r_wc = rotation.normalized().toRotationMatrix();
  const Eigen::Vector3f p_c = r_wc.transpose() * (p_mm - eye_mm());  // camera frame, looks along -z
  float ndc_x, ndc_y;
  if (pinhole) {
    const PinholeIntrinsics& k = *pinhole;
    const double depth = -double(p_c.z());
    if (!(depth > 0.0)) return false;
    const double u = k.cx_px + k.f_px * double(p_c.x()) / depth, v = k.cy_px - k.f_px * double(p_c.y()) / depth;
    out_px = Eigen::Vector2f(float(u * width_px / k.width_px), float(v * height_px / k.height_px));
    return out_px.allFinite();
  }
  if (orthographic) {
    // Behind the stand-off plane where orthographic rays start.
    const float standoff = std::max(distance_mm, kOrthoStandoffMm);
    if (-p_c.z() < distance_mm - standoff) return false;
    const float half_h = distance_mm * t;
    ndc_x = p_c.x() / (half_h * aspect);
    ndc_y = p_c.y() / half_h;
  } else {
    const float depth = -p_c.z();
    if (!(depth > 0.0f)) return false;
    ndc_x = p_c.x() / (depth * t * aspect);
    ndc_y = p_c.y() / (depth * t);
  }
  out_px = Eigen::Vector2f(0.5f * (ndc_x + 1.0f) * width_px, 0.5f * (1.0f - ndc_y) * height_px);
  return out_px.allFinite();
}

}  // namespace og
