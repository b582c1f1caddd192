#pragma once
// A 3D view camera that orbits a target point: view and projection matrices, mouse/touch/key
// manipulation, standard anatomical views and screen rays for picking.
//
// The world frame is the CT frame (patient LPS, mm): +x patient left, +y posterior, +z superior.
// The camera looks along its -z axis with +y up (OpenGL convention); NDC depth is [-1, 1].
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>

namespace og {

/// A ray in the world frame: origin (mm) and unit direction.
struct Ray {
  Eigen::Vector3f origin_mm;
  Eigen::Vector3f direction;
};

/// Axis-aligned box in the world frame (mm).
struct Box3 {
  Eigen::Vector3f min_mm{0, 0, 0}, max_mm{0, 0, 0};
  bool valid() const { return (max_mm.array() >= min_mm.array()).all(); }
  Eigen::Vector3f center() const { return 0.5f * (min_mm + max_mm); }
  float radius() const { return 0.5f * (max_mm - min_mm).norm(); }
};

/// Standard views of a patient in the CT frame. Frontal looks at the face from anterior with the
/// patient's left on the screen's right; lateral-left looks at the patient's left side from the left;
/// top looks down from superior with anterior at the top of the screen; bottom looks up from
/// inferior with anterior at the top.
enum class StandardView { Frontal, Posterior, LateralLeft, LateralRight, Top, Bottom };

/// Parses "frontal", "posterior", "lateral-left", "lateral-right", "top", "bottom"; false if unknown.
bool parse_standard_view(const char* name, StandardView& out);
const char* standard_view_name(StandardView v);

/// Intrinsics of a pinhole camera with square pixels (computer-vision convention): a point at
/// (x, y, z) in the vision camera frame (x right, y down, z forward, mm) lands on pixel
/// (cx_px + f_px x / z, cy_px + f_px y / z) of a width_px x height_px image, origin top-left,
/// pixel (0,0) covering [0,1) x [0,1).
struct PinholeIntrinsics {
  double f_px = 0, cx_px = 0, cy_px = 0;
  int width_px = 0, height_px = 0;
  bool operator==(const PinholeIntrinsics&) const = default;
};

class Camera {
 public:
  Eigen::Vector3f target_mm{0, 0, 0};   ///< orbit centre
  float distance_mm = 500.0f;            ///< eye to target
  Eigen::Quaternionf rotation = Eigen::Quaternionf::Identity();  ///< R_world_camera
  float fov_y_deg = 30.0f;               ///< vertical field of view (perspective)
  bool orthographic = false;             ///< orthographic: the view height is the perspective one at the target
  /// When set, projection(), project() and screen_ray() use these intrinsics (fov_y_deg and
  /// orthographic are ignored) and map onto the intrinsics' image whatever the viewport's size.
  std::optional<PinholeIntrinsics> pinhole;

  /// Sets an explicit pinhole camera: intrinsics and the pose (R_cam_world, t_cam_world_mm) that
  /// maps a world point p to the vision camera frame, p_cam = R p + t (x right, y down, z forward).
  /// Keeps distance_mm (the target is placed that far along the optical axis). Throws
  /// og::ArgumentError on non-positive sizes or focal length, or a non-rotation R.
  void set_pinhole(const PinholeIntrinsics& intrinsics, const Eigen::Matrix3d& R_cam_world,
                   const Eigen::Vector3d& t_cam_world_mm);
  /// The axes the standard views are given in, as columns in the world frame (identity: the world
  /// axes). A case in its natural head position sets the NHP axes here, so "frontal" faces the
  /// patient as the photograph did.
  Eigen::Matrix3f view_frame = Eigen::Matrix3f::Identity();

  /// Value equality, member by member (the rotation by its coefficients).
  bool operator==(const Camera& o) const {
    return target_mm == o.target_mm && distance_mm == o.distance_mm && rotation.coeffs() == o.rotation.coeffs() &&
           fov_y_deg == o.fov_y_deg && orthographic == o.orthographic && pinhole == o.pinhole && view_frame == o.view_frame;
  }

  Eigen::Vector3f eye_mm() const;
  Eigen::Vector3f forward() const;  ///< unit, world frame (camera -z)
  Eigen::Vector3f up() const;       ///< unit, world frame (camera +y)
  Eigen::Vector3f right() const;    ///< unit, world frame (camera +x)

  /// T_camera_world (OpenGL view matrix).
  Eigen::Matrix4f view() const;
  /// Projection for the given aspect (width / height); near/far planes fitted to `scene_radius_mm`
  /// around the target so the whole scene stays inside the depth range.
  Eigen::Matrix4f projection(float aspect, float scene_radius_mm) const;

  /// Rotates about the target: dx_px turns about the camera's up axis, dy_px about its right axis
  /// (after the first turn); `deg_per_px` degrees per pixel. The scene follows the cursor: dragging
  /// right turns the front of the scene to the right, dragging down brings its top towards the viewer.
  void orbit(float dx_px, float dy_px, float deg_per_px = 0.3f);
  /// Moves the target in the view plane so the point under the cursor follows it (viewport height
  /// in px gives the scale).
  void pan(float dx_px, float dy_px, float viewport_height_px);
  /// Multiplies the distance by `factor` (< 1 zooms in), clamped to a sane range.
  void zoom(float factor);
  /// Zooms as zoom() does, keeping the point under pixel (x_px, y_px) of a width x height viewport
  /// where it is on the screen (the point in the plane through the target, facing the camera): the
  /// wheel zooms where the cursor is.
  void zoom_at(float factor, float x_px, float y_px, float width_px, float height_px);

  /// Sets the rotation for a standard view, keeping target and distance.
  void set_view(StandardView v);
  /// Centres on `box` and sets the distance so it fills the viewport of the given aspect.
  void fit(const Box3& box, float aspect);

  /// The world ray through pixel (x_px, y_px) of a width x height viewport (origin top-left,
  /// y down, pixel centres at +0.5). Perspective: from the eye. Orthographic: along forward(), from
  /// the orthographic near plane, which lies at least 1 m in front of the target (so a camera zoomed
  /// in until its eye is inside the scene still picks what it shows).
  Ray screen_ray(float x_px, float y_px, float width_px, float height_px) const;
  /// Projects a world point to pixel coordinates (origin top-left); false when behind the camera.
  bool project(const Eigen::Vector3f& p_mm, float width_px, float height_px, Eigen::Vector2f& out_px) const;
};

}  // namespace og
