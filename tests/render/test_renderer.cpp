// The renderer, headless (EGL, llvmpipe here): pictures checked against what the scene must give.
#include <gtest/gtest.h>

#include <cmath>
#include <tuple>

#include "engine/gl_context.h"
#include "engine/renderer.h"

namespace {

// One GL context for the whole suite (creating one per test is slow on llvmpipe).
class RendererTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    context_ = new og::gfx::HeadlessContext();
    renderer_ = new og::gfx::Renderer();
  }
  static void TearDownTestSuite() {
    delete renderer_;
    delete context_;
  }
  static og::gfx::HeadlessContext* context_;
  static og::gfx::Renderer* renderer_;

  static std::array<int, 4> pixel(const og::Image& im, int x, int y) {
    const size_t i = (size_t(y) * size_t(im.width) + size_t(x)) * 4;
    return {im.rgba[i], im.rgba[i + 1], im.rgba[i + 2], im.rgba[i + 3]};
  }
  static og::Mesh box(const Eigen::Vector3f& lo, const Eigen::Vector3f& hi) {
    og::Mesh m;
    for (int c = 0; c < 8; ++c)
      m.positions_mm.emplace_back((c & 1) ? hi.x() : lo.x(), (c & 2) ? hi.y() : lo.y(), (c & 4) ? hi.z() : lo.z());
    m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                   {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
    return m;
  }
  static og::Camera frontal(const Eigen::Vector3f& target, float distance) {
    og::Camera cam;
    cam.set_view(og::StandardView::Frontal);
    cam.target_mm = target;
    cam.distance_mm = distance;
    return cam;
  }
};
og::gfx::HeadlessContext* RendererTest::context_ = nullptr;
og::gfx::Renderer* RendererTest::renderer_ = nullptr;

}  // namespace

TEST_F(RendererTest, AMeshCoversTheCentreAndLeavesTheBackgroundExact) {
  og::gfx::RenderTarget target;
  target.resize(160, 120);
  const og::gfx::MeshId id = renderer_->upload(box({-10, -10, -10}, {10, 10, 10}));
  og::gfx::Scene3D scene;
  scene.background = {0.0f, 0.0f, 1.0f, 1.0f};
  scene.meshes.push_back({id, Eigen::Matrix4f::Identity(), {1.0f, 1.0f, 1.0f, 1.0f}});
  renderer_->render_3d(target, scene, frontal({0, 0, 0}, 200));
  const og::Image im = target.read();
  EXPECT_EQ(pixel(im, 0, 0), (std::array<int, 4>{0, 0, 255, 255}));
  const auto c = pixel(im, 80, 60);
  EXPECT_GT(c[0], 60);  // lit white box, not the blue background
  EXPECT_EQ(c[0], c[2]) << "a white box is grey, not tinted";
  // A 20 mm box at 200 mm with a 30 degree field of view spans about 20/(2*200*tan 15deg) = 19 % of
  // the height: rows 60 +- 11 are covered, rows 60 +- 16 are not.
  EXPECT_NE(pixel(im, 80, 50)[2], 255);
  EXPECT_EQ(pixel(im, 80, 43), (std::array<int, 4>{0, 0, 255, 255}));
  renderer_->release(id);
}

TEST_F(RendererTest, ModelTransformMovesTheMeshOnScreen) {
  og::gfx::RenderTarget target;
  target.resize(160, 120);
  const og::gfx::MeshId id = renderer_->upload(box({-5, -5, -5}, {5, 5, 5}));
  og::gfx::Scene3D scene;
  scene.background = {0, 0, 0, 1};
  Eigen::Matrix4f T = Eigen::Matrix4f::Identity();
  T(0, 3) = 30.0f;  // 30 mm toward the patient's left: the screen's right in a frontal view
  scene.meshes.push_back({id, T, {1, 1, 1, 1}});
  const og::Camera cam = frontal({0, 0, 0}, 200);
  renderer_->render_3d(target, scene, cam);
  const og::Image im = target.read();
  Eigen::Vector2f px;
  ASSERT_TRUE(cam.project({30, -5, 0}, 160, 120, px));
  EXPECT_GT(pixel(im, int(px.x()), int(px.y()))[0], 40);
  EXPECT_EQ(pixel(im, 80, 60)[0], 0);
  renderer_->release(id);
}

TEST_F(RendererTest, TransparentMeshBlendsOverWhatIsBehindIt) {
  og::gfx::RenderTarget target;
  target.resize(100, 100);
  const og::gfx::MeshId front = renderer_->upload(box({-20, -40, -20}, {20, -30, 20}));
  const og::gfx::MeshId back = renderer_->upload(box({-20, 0, -20}, {20, 10, 20}));
  og::gfx::Scene3D scene;
  scene.background = {0, 0, 0, 1};
  scene.meshes.push_back({back, Eigen::Matrix4f::Identity(), {1, 0, 0, 1}});
  renderer_->render_3d(target, scene, frontal({0, 0, 0}, 250));
  const auto red_only = pixel(target.read(), 50, 50);
  scene.meshes.push_back({front, Eigen::Matrix4f::Identity(), {0, 0, 1, 0.5f}});
  renderer_->render_3d(target, scene, frontal({0, 0, 0}, 250));
  const auto blended = pixel(target.read(), 50, 50);
  EXPECT_GT(red_only[0], 60);
  EXPECT_LT(red_only[2], 40) << "red box: at most a little white specular";
  EXPECT_GT(blended[2], 20) << "the see-through blue box shows";
  EXPECT_GT(blended[0], 20) << "the red box shows through it";
  EXPECT_LT(blended[0], red_only[0]);
  renderer_->release(front);
  renderer_->release(back);
}

TEST_F(RendererTest, OnTopPolylinesShowThroughMeshesDepthTestedOnesDoNot) {
  og::gfx::RenderTarget target;
  target.resize(100, 100);
  const og::gfx::MeshId id = renderer_->upload(box({-20, -10, -20}, {20, 10, 20}));
  og::gfx::Scene3D scene;
  scene.background = {0, 0, 0, 1};
  scene.meshes.push_back({id, Eigen::Matrix4f::Identity(), {0.2f, 0.2f, 0.2f, 1}});
  og::gfx::DrawPolyline line;
  line.points_mm = {{-15, 30, 0}, {15, 30, 0}};  // behind the box (posterior)
  line.color = {0, 1, 0, 1};
  line.width_px = 5;
  scene.polylines.push_back(line);
  renderer_->render_3d(target, scene, frontal({0, 0, 0}, 250));
  EXPECT_LT(pixel(target.read(), 50, 50)[1], 120) << "hidden behind the box";
  scene.polylines[0].on_top = true;
  renderer_->render_3d(target, scene, frontal({0, 0, 0}, 250));
  EXPECT_EQ(pixel(target.read(), 50, 50)[1], 255) << "drawn over the box";
  renderer_->release(id);
}

TEST_F(RendererTest, SliceGreyFollowsWindowAndLevelOfTheVoxelUnderEachPixel) {
  // A ramp along x: HU = 100 * i on a 1 mm grid; an axial slice through it with window 1000,
  // level 500 maps HU h to grey (h - 0) / 1000.
  og::Volume v;
  v.dims = {11, 4, 3};
  v.voxels.resize(v.voxel_count());
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 11; ++i) v.voxels[v.index(i, j, k)] = int16_t(100 * i);
  renderer_->set_volume(v);
  og::SliceView sv;
  sv.axis = og::SliceAxis::Axial;
  sv.center_mm = {5, 1.5f, 1};
  sv.height_mm = 11;
  sv.window_hu = 1000;
  sv.level_hu = 500;
  og::gfx::RenderTarget target;
  target.resize(110, 110);
  sv.width_px = 110;
  sv.height_px = 110;
  renderer_->render_slice(target, sv);
  const og::Image im = target.read();
  for (int x : {15, 35, 55, 75, 95}) {
    const Eigen::Vector3f p = sv.to_world(float(x) + 0.5f, 55.5f);  // the pixel centre in mm
    const double hu = 100.0 * std::clamp(double(p.x()), 0.0, 10.0);  // linear interpolation of the ramp
    const double grey = std::clamp(hu / 1000.0, 0.0, 1.0) * 255.0;
    EXPECT_NEAR(pixel(im, x, 55)[0], grey, 3.0) << "x " << x;
  }
  // Outside the volume (y beyond the 4 rows) the slice is black.
  EXPECT_EQ(pixel(im, 55, 2)[0], 0);
}

TEST_F(RendererTest, LabelsAreProjectedWhereTheCameraPutsTheirAnchors) {
  og::gfx::RenderTarget target;
  target.resize(200, 100);
  og::gfx::Scene3D scene;
  scene.labels.push_back({{10, 0, 5}, "N"});
  scene.labels.push_back({{0, -400, 0}, "behind"});  // behind the camera
  const og::Camera cam = frontal({0, 0, 0}, 200);
  const auto labels = renderer_->render_3d(target, scene, cam);
  ASSERT_EQ(labels.size(), 2u);
  Eigen::Vector2f px;
  ASSERT_TRUE(cam.project({10, 0, 5}, 200, 100, px));
  EXPECT_TRUE(labels[0].in_front);
  EXPECT_NEAR(labels[0].position_px.x(), px.x(), 1e-3);
  EXPECT_GT(labels[0].position_px.x(), 100.0f) << "patient left is on the screen's right in a frontal view";
  EXPECT_LT(labels[0].position_px.y(), 50.0f) << "superior is up";
  EXPECT_FALSE(labels[1].in_front);
}

// A closed mesh culls its back faces (they cannot show from outside): the picture is the open
// mesh's, from outside, mirrored, and from inside (where the near plane cuts into it and the
// culling is off: the inside is seen, darker, as before).
TEST_F(RendererTest, AClosedMeshLooksTheSameWithItsBackFacesCulled) {
  const og::Mesh cube = box({-10, -10, -10}, {10, 10, 10});
  const og::gfx::MeshId open = renderer_->upload(cube), closed = renderer_->upload(cube, true);
  og::gfx::RenderTarget target;
  target.resize(160, 120);
  auto draw = [&](og::gfx::MeshId id, const Eigen::Matrix4f& T, const og::Camera& cam) {
    og::gfx::Scene3D scene;
    scene.background = {0.0f, 0.0f, 1.0f, 1.0f};
    scene.meshes.push_back({id, T, {1.0f, 1.0f, 1.0f, 1.0f}});
    renderer_->render_3d(target, scene, cam);
    return target.read();
  };
  og::Camera outside = frontal({0, 0, 0}, 200);
  outside.orbit(30.0f, 20.0f);
  Eigen::Matrix4f mirror = Eigen::Matrix4f::Identity();
  mirror(0, 0) = -1.0f;
  mirror(0, 3) = 3.0f;
  og::Camera inside = frontal({0, 0, 0}, 5);  // the eye inside the cube
  for (const auto& [T, cam, what] : {std::tuple{Eigen::Matrix4f(Eigen::Matrix4f::Identity()), outside, "outside"},
                                     std::tuple{mirror, outside, "mirrored"},
                                     std::tuple{Eigen::Matrix4f(Eigen::Matrix4f::Identity()), inside, "inside"}}) {
    const og::Image a = draw(open, T, cam), b = draw(closed, T, cam);
    const og::ImageDiff diff = og::compare_images(a, b, 0);
    EXPECT_EQ(diff.fraction_pixels_over, 0.0) << what;
    // The cube is on screen (not the background everywhere).
    EXPECT_NE(pixel(b, 80, 60), (std::array<int, 4>{0, 0, 255, 255})) << what;
  }
  renderer_->release(open);
  renderer_->release(closed);
}
