// og::Camera against the anatomy it is meant to show: each standard view must put the patient's
// left, anterior and superior where a clinician expects them, and rays, projection, fitting and
// manipulation must agree with each other.
//
// World = CT frame, patient LPS (mm): +x patient left, +y posterior, +z superior.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "engine/camera.h"
#include "engine/error.h"

namespace {

constexpr float kW = 800.0f, kH = 600.0f;

og::Camera camera_at(og::StandardView v, bool ortho = false) {
  og::Camera c;
  c.target_mm = Eigen::Vector3f(12.0f, -30.0f, 80.0f);
  c.distance_mm = 400.0f;
  c.orthographic = ortho;
  c.set_view(v);
  return c;
}

Eigen::Vector2f projected(const og::Camera& c, const Eigen::Vector3f& p) {
  Eigen::Vector2f px;
  EXPECT_TRUE(c.project(p, kW, kH, px)) << "point " << p.transpose() << " is behind the camera";
  return px;
}

/// Screen offset (right, up) in pixels of target + offset relative to the viewport centre.
Eigen::Vector2f screen_offset(const og::Camera& c, const Eigen::Vector3f& offset) {
  const Eigen::Vector2f px = projected(c, c.target_mm + offset);
  return {px.x() - 0.5f * kW, 0.5f * kH - px.y()};
}

const Eigen::Vector3f kLeft(10, 0, 0), kPosterior(0, 10, 0), kSuperior(0, 0, 10);
const Eigen::Vector3f kAnterior = -kPosterior, kRight = -kLeft, kInferior = -kSuperior;

}  // namespace

TEST(Camera, StandardViewNamesRoundTrip) {
  for (og::StandardView v : {og::StandardView::Frontal, og::StandardView::Posterior, og::StandardView::LateralLeft,
                             og::StandardView::LateralRight, og::StandardView::Top, og::StandardView::Bottom}) {
    og::StandardView parsed{};
    ASSERT_TRUE(og::parse_standard_view(og::standard_view_name(v), parsed)) << og::standard_view_name(v);
    EXPECT_EQ(parsed, v);
  }
  og::StandardView out = og::StandardView::Top;
  EXPECT_TRUE(og::parse_standard_view("lateral-left", out));
  EXPECT_EQ(out, og::StandardView::LateralLeft);
  EXPECT_FALSE(og::parse_standard_view("sideways", out));
  EXPECT_FALSE(og::parse_standard_view(nullptr, out));
  EXPECT_EQ(out, og::StandardView::LateralLeft);  // untouched on failure
}

TEST(Camera, FrontalViewShowsFaceWithPatientLeftOnScreenRightAndSuperiorUp) {
  for (bool ortho : {false, true}) {
    const og::Camera c = camera_at(og::StandardView::Frontal, ortho);
    EXPECT_LT(c.eye_mm().y(), c.target_mm.y()) << "the eye is anterior of the target";
    EXPECT_TRUE(c.forward().isApprox(Eigen::Vector3f(0, 1, 0), 1e-6f));
    EXPECT_GT(screen_offset(c, kLeft).x(), 10.0f) << "patient left projects right of centre";
    EXPECT_LT(screen_offset(c, kRight).x(), -10.0f);
    EXPECT_NEAR(screen_offset(c, kLeft).y(), 0.0f, 1e-3f);
    EXPECT_GT(screen_offset(c, kSuperior).y(), 10.0f) << "superior projects above centre";
    EXPECT_NEAR(screen_offset(c, kSuperior).x(), 0.0f, 1e-3f);
    // Anterior is nearer the eye than posterior.
    EXPECT_LT((c.target_mm + kAnterior - c.eye_mm()).norm(), (c.target_mm + kPosterior - c.eye_mm()).norm());
  }
}

TEST(Camera, PosteriorViewLooksForwardFromBehindWithPatientLeftOnScreenLeft) {
  const og::Camera c = camera_at(og::StandardView::Posterior);
  EXPECT_GT(c.eye_mm().y(), c.target_mm.y());
  EXPECT_TRUE(c.forward().isApprox(Eigen::Vector3f(0, -1, 0), 1e-6f));
  EXPECT_LT(screen_offset(c, kLeft).x(), -10.0f);
  EXPECT_GT(screen_offset(c, kSuperior).y(), 10.0f);
}

TEST(Camera, LateralLeftViewLooksAtThePatientsLeftSideWithFaceOnScreenLeft) {
  const og::Camera c = camera_at(og::StandardView::LateralLeft);
  EXPECT_GT(c.eye_mm().x(), c.target_mm.x()) << "the eye is on the patient's left";
  EXPECT_TRUE(c.forward().isApprox(Eigen::Vector3f(-1, 0, 0), 1e-6f));
  EXPECT_LT(screen_offset(c, kAnterior).x(), -10.0f) << "the face points to the screen's left";
  EXPECT_GT(screen_offset(c, kSuperior).y(), 10.0f);
  EXPECT_LT((c.target_mm + kLeft - c.eye_mm()).norm(), (c.target_mm + kRight - c.eye_mm()).norm());
}

TEST(Camera, LateralRightViewLooksAtThePatientsRightSideWithFaceOnScreenRight) {
  const og::Camera c = camera_at(og::StandardView::LateralRight);
  EXPECT_LT(c.eye_mm().x(), c.target_mm.x());
  EXPECT_TRUE(c.forward().isApprox(Eigen::Vector3f(1, 0, 0), 1e-6f));
  EXPECT_GT(screen_offset(c, kAnterior).x(), 10.0f);
  EXPECT_GT(screen_offset(c, kSuperior).y(), 10.0f);
}

TEST(Camera, TopViewLooksDownWithAnteriorAtTheTopOfTheScreen) {
  const og::Camera c = camera_at(og::StandardView::Top);
  EXPECT_GT(c.eye_mm().z(), c.target_mm.z());
  EXPECT_TRUE(c.forward().isApprox(Eigen::Vector3f(0, 0, -1), 1e-6f));
  EXPECT_GT(screen_offset(c, kAnterior).y(), 10.0f) << "anterior at the top";
  // Seen from above with the face up, the patient's left is on the screen's left.
  EXPECT_LT(screen_offset(c, kLeft).x(), -10.0f);
}

TEST(Camera, BottomViewLooksUpWithAnteriorAtTheTopOfTheScreen) {
  const og::Camera c = camera_at(og::StandardView::Bottom);
  EXPECT_LT(c.eye_mm().z(), c.target_mm.z());
  EXPECT_TRUE(c.forward().isApprox(Eigen::Vector3f(0, 0, 1), 1e-6f));
  EXPECT_GT(screen_offset(c, kAnterior).y(), 10.0f);
  EXPECT_GT(screen_offset(c, kLeft).x(), 10.0f);
  EXPECT_LT(screen_offset(c, kInferior).norm(), 1e-3f);  // along the line of sight
}

TEST(Camera, AxesAreOrthonormalAndRightHanded) {
  for (og::StandardView v : {og::StandardView::Frontal, og::StandardView::Posterior, og::StandardView::LateralLeft,
                             og::StandardView::LateralRight, og::StandardView::Top, og::StandardView::Bottom}) {
    const og::Camera c = camera_at(v);
    EXPECT_NEAR(c.right().dot(c.up()), 0.0f, 1e-6f);
    EXPECT_NEAR(c.right().dot(c.forward()), 0.0f, 1e-6f);
    EXPECT_TRUE(c.right().cross(c.up()).isApprox(-c.forward(), 1e-6f)) << og::standard_view_name(v);
    EXPECT_NEAR((c.eye_mm() - c.target_mm).norm(), c.distance_mm, 1e-3f);
  }
}

TEST(Camera, ViewMatrixMapsEyeToOriginAndTargetAlongMinusZ) {
  og::Camera c = camera_at(og::StandardView::LateralLeft);
  c.orbit(37.0f, -21.0f);
  const Eigen::Matrix4f v = c.view();
  const Eigen::Vector4f eye = v * c.eye_mm().homogeneous();
  const Eigen::Vector4f target = v * c.target_mm.homogeneous();
  EXPECT_LT(eye.head<3>().norm(), 1e-3f);
  EXPECT_NEAR(target.x(), 0.0f, 1e-3f);
  EXPECT_NEAR(target.y(), 0.0f, 1e-3f);
  EXPECT_NEAR(target.z(), -c.distance_mm, 1e-3f);
}

TEST(Camera, ProjectionKeepsTheSceneInsideTheDepthRange) {
  for (bool ortho : {false, true}) {
    for (float distance : {30.0f, 400.0f, 5000.0f}) {
      og::Camera c = camera_at(og::StandardView::Frontal, ortho);
      c.distance_mm = distance;
      const float radius = 120.0f;
      const Eigen::Matrix4f pv = c.projection(kW / kH, radius) * c.view();
      // The nearest and farthest points of the scene sphere along the view axis, unless the eye is
      // inside the sphere (perspective), where only points in front of the eye can be shown.
      for (float s : {-1.0f, -0.5f, 0.0f, 0.5f, 1.0f}) {
        const Eigen::Vector3f p = c.target_mm + s * radius * c.forward();
        if (!ortho && (p - c.eye_mm()).dot(c.forward()) < 0.2f) continue;
        const Eigen::Vector4f clip = pv * p.homogeneous();
        ASSERT_GT(clip.w(), 0.0f);
        const float z = clip.z() / clip.w();
        EXPECT_GE(z, -1.0f) << "ortho " << ortho << " distance " << distance << " s " << s;
        EXPECT_LE(z, 1.0f) << "ortho " << ortho << " distance " << distance << " s " << s;
      }
    }
  }
  EXPECT_THROW(og::Camera().projection(0.0f, 10.0f), og::ArgumentError);
}

TEST(Camera, ProjectionMatrixAgreesWithProject) {
  for (bool ortho : {false, true}) {
    og::Camera c = camera_at(og::StandardView::Frontal, ortho);
    c.orbit(100.0f, 40.0f);
    const Eigen::Matrix4f pv = c.projection(kW / kH, 200.0f) * c.view();
    const Eigen::Vector3f p = c.target_mm + Eigen::Vector3f(30, -20, 45);
    const Eigen::Vector4f clip = pv * p.homogeneous();
    const Eigen::Vector2f ndc = clip.head<2>() / clip.w();
    const Eigen::Vector2f px = projected(c, p);
    EXPECT_NEAR(px.x(), 0.5f * (ndc.x() + 1.0f) * kW, 1e-2f) << "ortho " << ortho;
    EXPECT_NEAR(px.y(), 0.5f * (1.0f - ndc.y()) * kH, 1e-2f) << "ortho " << ortho;
  }
}

TEST(Camera, ScreenRayThroughTheViewportCentreGoesThroughTheTarget) {
  for (bool ortho : {false, true}) {
    og::Camera c = camera_at(og::StandardView::Frontal, ortho);
    c.orbit(55.0f, 13.0f);
    for (auto [w, h] : {std::pair{kW, kH}, std::pair{801.0f, 601.0f}}) {
      const og::Ray r = c.screen_ray(0.5f * w, 0.5f * h, w, h);
      EXPECT_NEAR(r.direction.norm(), 1.0f, 1e-6f);
      EXPECT_TRUE(r.direction.isApprox(c.forward(), 1e-5f));
      const Eigen::Vector3f to_target = c.target_mm - r.origin_mm;
      EXPECT_LT(to_target.cross(r.direction).norm(), 1e-3f) << "ortho " << ortho << " viewport " << w;
      EXPECT_GT(to_target.dot(r.direction), 0.0f);
    }
  }
}

TEST(Camera, ProjectInvertsScreenRayForPerspectiveAndOrthographic) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> ux(0.0f, kW), uy(0.0f, kH), ud(5.0f, 900.0f);
  for (bool ortho : {false, true}) {
    og::Camera c = camera_at(og::StandardView::Top, ortho);
    c.orbit(210.0f, -75.0f);
    for (int i = 0; i < 200; ++i) {
      const float x = ux(rng), y = uy(rng), d = ud(rng);
      const og::Ray r = c.screen_ray(x, y, kW, kH);
      Eigen::Vector2f px;
      ASSERT_TRUE(c.project(r.origin_mm + d * r.direction, kW, kH, px));
      EXPECT_NEAR(px.x(), x, 2e-2f) << "ortho " << ortho << " d " << d;
      EXPECT_NEAR(px.y(), y, 2e-2f) << "ortho " << ortho << " d " << d;
    }
  }
}

TEST(Camera, OrthographicRaysAreParallelAndStartInFrontOfTheTargetEvenWhenZoomedIn) {
  og::Camera c = camera_at(og::StandardView::Frontal, true);
  c.distance_mm = 20.0f;  // the eye would be inside a skull
  const og::Ray a = c.screen_ray(10.0f, 20.0f, kW, kH), b = c.screen_ray(700.0f, 500.0f, kW, kH);
  EXPECT_TRUE(a.direction.isApprox(b.direction, 1e-6f));
  EXPECT_GT((c.target_mm - a.origin_mm).dot(c.forward()), 500.0f);
  // The view height at the target is the perspective one.
  const float height = (c.screen_ray(400.0f, 0.0f, kW, kH).origin_mm - c.screen_ray(400.0f, kH, kW, kH).origin_mm).norm();
  EXPECT_NEAR(height, 2.0f * 20.0f * std::tan(15.0f * 3.14159265f / 180.0f), 1e-3f);
}

TEST(Camera, ProjectRejectsPointsBehindTheCamera) {
  const og::Camera c = camera_at(og::StandardView::Frontal);
  Eigen::Vector2f px;
  EXPECT_FALSE(c.project(c.eye_mm() - 10.0f * c.forward(), kW, kH, px));
  EXPECT_TRUE(c.project(c.target_mm, kW, kH, px));
  EXPECT_NEAR(px.x(), 0.5f * kW, 1e-3f);
  EXPECT_NEAR(px.y(), 0.5f * kH, 1e-3f);
  EXPECT_THROW(c.screen_ray(1.0f, 1.0f, 0.0f, kH), og::ArgumentError);
}

TEST(Camera, FitPutsAllBoxCornersInsideTheViewport) {
  og::Box3 box;
  box.min_mm = Eigen::Vector3f(-80, -120, -40);
  box.max_mm = Eigen::Vector3f(90, 60, 150);
  for (bool ortho : {false, true}) {
    for (float aspect : {0.5f, 1.0f, 2.0f}) {
      for (og::StandardView v : {og::StandardView::Frontal, og::StandardView::LateralLeft, og::StandardView::Top}) {
        og::Camera c;
        c.orthographic = ortho;
        c.set_view(v);
        c.orbit(33.0f, 17.0f);
        c.fit(box, aspect);
        EXPECT_TRUE(c.target_mm.isApprox(box.center(), 1e-5f));
        const float h = 500.0f, w = aspect * h;
        float max_extent = 0.0f;  // largest corner offset from the centre, as a fraction of the half-size
        for (int i = 0; i < 8; ++i) {
          const Eigen::Vector3f p((i & 1) ? box.max_mm.x() : box.min_mm.x(), (i & 2) ? box.max_mm.y() : box.min_mm.y(),
                                  (i & 4) ? box.max_mm.z() : box.min_mm.z());
          Eigen::Vector2f px;
          ASSERT_TRUE(c.project(p, w, h, px));
          EXPECT_GT(px.x(), 0.0f);
          EXPECT_LT(px.x(), w);
          EXPECT_GT(px.y(), 0.0f);
          EXPECT_LT(px.y(), h);
          max_extent = std::max({max_extent, std::abs(px.x() - 0.5f * w) / (0.5f * w),
                                 std::abs(px.y() - 0.5f * h) / (0.5f * h)});
        }
        EXPECT_GT(max_extent, 0.4f) << "the box fills a fair part of the view (not fitted far away)";
      }
    }
  }
  EXPECT_THROW(og::Camera().fit(og::Box3{Eigen::Vector3f(1, 1, 1), Eigen::Vector3f(0, 0, 0)}, 1.0f), og::ArgumentError);
}

TEST(Camera, OrbitByAFullTurnOfPixelsReturnsToTheStart) {
  og::Camera c = camera_at(og::StandardView::LateralRight);
  c.orbit(123.0f, -45.0f);
  const og::Camera start = c;
  const float deg_per_px = 0.3f, full_turn_px = 360.0f / deg_per_px;
  c.orbit(full_turn_px, 0.0f, deg_per_px);
  EXPECT_TRUE(c.eye_mm().isApprox(start.eye_mm(), 1e-4f));
  EXPECT_TRUE(c.up().isApprox(start.up(), 1e-4f));
  c.orbit(0.0f, full_turn_px, deg_per_px);
  EXPECT_TRUE(c.eye_mm().isApprox(start.eye_mm(), 1e-4f));
  EXPECT_TRUE(c.up().isApprox(start.up(), 1e-4f));
  c.orbit(full_turn_px, full_turn_px, deg_per_px);
  EXPECT_TRUE(c.eye_mm().isApprox(start.eye_mm(), 1e-4f));
  EXPECT_TRUE(c.right().isApprox(start.right(), 1e-4f));
}

TEST(Camera, OrbitKeepsTargetAndDistanceAndTurnsTheSceneWithTheCursor) {
  og::Camera c = camera_at(og::StandardView::Frontal);
  const Eigen::Vector3f target = c.target_mm;
  // A quarter turn dragging right: the face moves right with the cursor, so the patient's right
  // side (on the screen's left) turns towards the viewer: the lateral-right view.
  c.orbit(90.0f / 0.3f, 0.0f);
  EXPECT_TRUE(c.target_mm.isApprox(target));
  EXPECT_NEAR((c.eye_mm() - c.target_mm).norm(), 400.0f, 1e-3f);
  EXPECT_TRUE(c.forward().isApprox(Eigen::Vector3f(1, 0, 0), 1e-5f)) << c.forward().transpose();
  EXPECT_TRUE(c.up().isApprox(Eigen::Vector3f(0, 0, 1), 1e-5f));
  // Dragging down: the camera rises, so it ends up looking down at the top of the head.
  og::Camera d = camera_at(og::StandardView::Frontal);
  d.orbit(0.0f, 90.0f / 0.3f);
  EXPECT_TRUE(d.forward().isApprox(Eigen::Vector3f(0, 0, -1), 1e-5f)) << d.forward().transpose();
  EXPECT_NEAR(d.rotation.norm(), 1.0f, 1e-6f);
}

TEST(Camera, PanKeepsDistanceAndMovesTheSceneWithTheCursor) {
  og::Camera c = camera_at(og::StandardView::Frontal);
  c.orbit(40.0f, 25.0f);
  const Eigen::Vector3f p = c.target_mm + Eigen::Vector3f(5, 3, -7);
  const Eigen::Vector2f before = projected(c, p);
  const Eigen::Vector3f forward = c.forward();
  c.pan(37.0f, -12.0f, kH);
  EXPECT_NEAR(c.distance_mm, 400.0f, 1e-4f);
  EXPECT_TRUE(c.forward().isApprox(forward, 1e-6f));
  EXPECT_GT(projected(c, p).x(), before.x()) << "dragging right moves the scene right";
  EXPECT_LT(projected(c, p).y(), before.y()) << "dragging up moves the scene up";
  // A point in the target plane follows the cursor exactly.
  og::Camera d = camera_at(og::StandardView::Frontal);
  const Eigen::Vector2f t0 = projected(d, d.target_mm);
  const Eigen::Vector3f old_target = d.target_mm;
  d.pan(37.0f, -12.0f, kH);
  const Eigen::Vector2f t1 = projected(d, old_target);
  EXPECT_NEAR(t1.x() - t0.x(), 37.0f, 1e-2f);
  EXPECT_NEAR(t1.y() - t0.y(), -12.0f, 1e-2f);
}

TEST(Camera, ZoomScalesDistanceWithinLimits) {
  og::Camera c;
  c.distance_mm = 100.0f;
  c.zoom(0.5f);
  EXPECT_FLOAT_EQ(c.distance_mm, 50.0f);
  for (int i = 0; i < 100; ++i) c.zoom(0.1f);
  EXPECT_FLOAT_EQ(c.distance_mm, 1.0f);
  for (int i = 0; i < 100; ++i) c.zoom(10.0f);
  EXPECT_FLOAT_EQ(c.distance_mm, 1e5f);
  EXPECT_THROW(c.zoom(0.0f), og::ArgumentError);
  EXPECT_THROW(c.zoom(std::nanf("")), og::ArgumentError);
}

TEST(Camera, TheWheelZoomsWhereTheCursorIs) {
  // A point in the target plane under the cursor stays under it (projected by project(), not by
  // the zoom's own arithmetic), in perspective and orthographic; the centre of the view zooms like
  // zoom() and the distance is scaled the same way.
  for (bool ortho : {false, true}) {
    og::Camera cam;
    cam.set_view(og::StandardView::Frontal);
    cam.target_mm = {10, -20, 30};
    cam.distance_mm = 400;
    cam.orthographic = ortho;
    const float w = 900, h = 600, x = 700, y = 150;
    const og::Ray ray = cam.screen_ray(x, y, w, h);
    // Where that ray meets the plane through the target facing the camera.
    const Eigen::Vector3f n = cam.forward();
    const float t = n.dot(cam.target_mm - ray.origin_mm) / n.dot(ray.direction);
    const Eigen::Vector3f p = ray.origin_mm + t * ray.direction;
    for (float f : {0.5f, 0.88f, 1.3f}) {
      og::Camera z = cam;
      z.zoom_at(f, x, y, w, h);
      EXPECT_NEAR(z.distance_mm, cam.distance_mm * f, 1e-3f);
      Eigen::Vector2f px;
      ASSERT_TRUE(z.project(p, w, h, px));
      EXPECT_NEAR(px.x(), x, 0.02f) << "ortho " << ortho << " factor " << f;
      EXPECT_NEAR(px.y(), y, 0.02f) << "ortho " << ortho << " factor " << f;
      og::Camera c = cam;
      c.zoom_at(f, w / 2, h / 2, w, h);
      EXPECT_LT((c.target_mm - cam.target_mm).norm(), 1e-4f) << "at the centre it is zoom()";
    }
  }
}
