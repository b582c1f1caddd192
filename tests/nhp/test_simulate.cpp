// Simulated NHP photographs: the pinhole render against the closed-form projection, the sphere
// image centre against a brute-force silhouette, the pose convention against the stated axes, the
// burnt markers against the sphere volume, and a synthetic head's photo against its truth.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <numbers>
#include <vector>

#include "../engine/test_support.h"
#include "engine/paths.h"
#include "engine/volume_io.h"
#include "nhp/simulate.h"

namespace og::nhp {
namespace {

std::array<int, 4> pixel(const Image& im, int x, int y) {
  const size_t i = (size_t(y) * size_t(im.width) + size_t(x)) * 4;
  return {im.rgba[i], im.rgba[i + 1], im.rgba[i + 2], im.rgba[i + 3]};
}

/// A marker's pixel: bright (blue > 170) and neutral (|red - blue| < 25; skin is reddish).
bool is_white(const std::array<int, 4>& p) { return p[2] > 170 && std::abs(p[0] - p[2]) < 25 && std::abs(p[1] - p[2]) < 25; }

/// Connected components (4-neighbour) of the pixels where `in` holds; each as its pixel list.
std::vector<std::vector<std::array<int, 2>>> blobs(const Image& im, const std::function<bool(int, int)>& in) {
  std::vector<uint8_t> seen(size_t(im.width) * size_t(im.height), 0);
  std::vector<std::vector<std::array<int, 2>>> out;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      if (seen[size_t(y) * size_t(im.width) + size_t(x)] || !in(x, y)) continue;
      std::vector<std::array<int, 2>> blob, stack{{x, y}};
      seen[size_t(y) * size_t(im.width) + size_t(x)] = 1;
      while (!stack.empty()) {
        const auto p = stack.back();
        stack.pop_back();
        blob.push_back(p);
        const int nb[4][2] = {{1, 0}, {-1, 0}, {0, 1}, {0, -1}};
        for (const auto& d : nb) {
          const int qx = p[0] + d[0], qy = p[1] + d[1];
          if (qx < 0 || qy < 0 || qx >= im.width || qy >= im.height) continue;
          uint8_t& s = seen[size_t(qy) * size_t(im.width) + size_t(qx)];
          if (s || !in(qx, qy)) continue;
          s = 1;
          stack.push_back({qx, qy});
        }
      }
      out.push_back(std::move(blob));
    }
  return out;
}

TEST(SimulatePose, AxesFollowTheStatedConvention) {
  const Eigen::Matrix3d R0 = head_rotation_cam_ct({});
  // NHP, no rotation: patient right (CT -x) = -x_cam, anterior (CT -y) = -z_cam, superior (CT +z) = -y_cam.
  EXPECT_LT((R0 * Eigen::Vector3d(-1, 0, 0) - Eigen::Vector3d(-1, 0, 0)).norm(), 1e-12);
  EXPECT_LT((R0 * Eigen::Vector3d(0, -1, 0) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12);
  EXPECT_LT((R0 * Eigen::Vector3d(0, 0, 1) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-12);
  // Yaw turns about superior (-y_cam), pitch about right (-x_cam), roll about anterior (-z_cam).
  const double a = 17.0, ar = a * std::numbers::pi / 180.0;
  auto about = [&](const Eigen::Vector3d& axis) -> Eigen::Matrix3d { return Eigen::AngleAxisd(ar, axis).toRotationMatrix() * R0; };
  EXPECT_LT((head_rotation_cam_ct({0, 0, a}) - about(-Eigen::Vector3d::UnitY())).norm(), 1e-12);
  EXPECT_LT((head_rotation_cam_ct({0, a, 0}) - about(-Eigen::Vector3d::UnitX())).norm(), 1e-12);
  EXPECT_LT((head_rotation_cam_ct({a, 0, 0}) - about(-Eigen::Vector3d::UnitZ())).norm(), 1e-12);
  const Eigen::Matrix3d R = head_rotation_cam_ct({5, -8, 12});
  EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
}

TEST(SimulateCamera, ThesisCameraFocalLength) {
  const CameraModel k = thesis_camera();
  EXPECT_EQ(k.width_px, 3216);
  EXPECT_EQ(k.height_px, 2136);
  EXPECT_NEAR(k.f_px, 14308.47, 0.01);  // eq. 11: 3216 * 105 / 23.6
  EXPECT_DOUBLE_EQ(k.cx_px, 1608.0);
  EXPECT_DOUBLE_EQ(k.cy_px, 1068.0);
}

TEST(SimulateCamera, SphereImageCentreMatchesBruteForceSilhouette) {
  const CameraModel k = thesis_camera();
  const std::vector<Eigen::Vector3d> centres{{0, 0, 1000}, {110, -70, 1000}, {300, 200, 400}};
  for (const Eigen::Vector3d& c : centres) {
    const double r = 25.0;
    // Silhouette: points c + r n with n . (c + r n) = 0, i.e. n . c_hat = -r / |c|.
    const Eigen::Vector3d ch = c.normalized();
    const Eigen::Vector3d e1 = ch.unitOrthogonal(), e2 = ch.cross(e1);
    const double ca = -r / c.norm(), sa = std::sqrt(1 - ca * ca);
    double umin = 1e30, umax = -1e30, vmin = 1e30, vmax = -1e30;
    for (int s = 0; s < 200000; ++s) {
      const double phi = 2 * std::numbers::pi * s / 200000.0;
      const Eigen::Vector3d p = c + r * (ca * ch + sa * (std::cos(phi) * e1 + std::sin(phi) * e2));
      const double u = k.cx_px + k.f_px * p.x() / p.z(), v = k.cy_px + k.f_px * p.y() / p.z();
      umin = std::min(umin, u), umax = std::max(umax, u), vmin = std::min(vmin, v), vmax = std::max(vmax, v);
    }
    const Eigen::Vector2d centre = sphere_image_centre_px(k, c, r);  // an ellipse's box centre is its centre
    EXPECT_NEAR(centre.x(), 0.5 * (umin + umax), 0.01);
    EXPECT_NEAR(centre.y(), 0.5 * (vmin + vmax), 0.01);
  }
  // On the axis the bias vanishes; off-axis it grows (tiny for 3 mm at 1 m).
  const Eigen::Vector2d on = sphere_image_centre_px(k, {0, 0, 1000}, 1.5);
  EXPECT_NEAR(on.x(), 1608.0, 1e-9);
  const Eigen::Vector3d corner(1600.0 / k.f_px * 1000, 1060.0 / k.f_px * 1000, 1000);
  const double bias = (sphere_image_centre_px(k, corner, 1.5) - k.project(corner)).norm();
  EXPECT_GT(bias, 1e-4);
  EXPECT_LT(bias, 0.02);
}

TEST(SimulateRender, PinholeSphereCentroidsLandOnTheProjection) {
  // A small off-centre camera and a rotated pose: spheres placed (by back-projection) at chosen
  // pixels, centre and corners; their image centroids must match u = cx + f x / z.
  CameraModel k;
  k.width_px = 640;
  k.height_px = 480;
  k.f_px = 2400.0;
  k.cx_px = 331.7;
  k.cy_px = 228.4;
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, -1, 0.5).normalized())).toRotationMatrix();
  const Eigen::Vector3d t(12.0, -40.0, 900.0);
  const std::vector<Eigen::Vector2d> targets{{331.7, 228.4}, {60.3, 50.8}, {590.2, 420.6}, {80.5, 400.1}, {560.9, 70.2}};
  const double z = 1000.0, radius = 5.0;
  std::vector<Eigen::Vector3d> centres_ct;
  for (const Eigen::Vector2d& px : targets) {
    const Eigen::Vector3d p_cam((px.x() - k.cx_px) / k.f_px * z, (px.y() - k.cy_px) / k.f_px * z, z);
    centres_ct.push_back(R.transpose() * (p_cam - t));
  }
  const Image im = render_pinhole(k, R, t, Mesh{}, centres_ct, radius);
  ASSERT_EQ(im.width, 640);
  ASSERT_EQ(im.height, 480);
  const auto bg = pixel(im, 0, im.height - 1);
  const auto found = blobs(im, [&](int x, int y) { return pixel(im, x, y) != bg; });
  ASSERT_EQ(found.size(), targets.size());
  double max_err = 0;
  for (size_t i = 0; i < targets.size(); ++i) {
    const Eigen::Vector3d p_cam = R * centres_ct[i] + t;
    const Eigen::Vector2d expected = k.project(p_cam);
    EXPECT_NEAR(expected.x(), targets[i].x(), 1e-9);
    // The blob nearest this target: its centroid (pixel centres at +0.5).
    double best = 1e30;
    Eigen::Vector2d centroid;
    size_t area = 0;
    for (const auto& b : found) {
      Eigen::Vector2d m = Eigen::Vector2d::Zero();
      for (const auto& p : b) m += Eigen::Vector2d(p[0] + 0.5, p[1] + 0.5);
      m /= double(b.size());
      if ((m - expected).norm() < best) best = (m - expected).norm(), centroid = m, area = b.size();
    }
    const double r_px = k.f_px * radius / z;
    EXPECT_NEAR(double(area), std::numbers::pi * r_px * r_px, 0.06 * std::numbers::pi * r_px * r_px) << i;
    max_err = std::max(max_err, (centroid - expected).norm());
    EXPECT_NEAR(centroid.x(), expected.x(), 0.2) << "sphere " << i;
    EXPECT_NEAR(centroid.y(), expected.y(), 0.2) << "sphere " << i;
  }
  std::printf("pinhole render: max |centroid - projection| = %.3f px\n", max_err);
}

TEST(SimulateBurn, PartialVolumeSumsToTheSphereVolume) {
  Eigen::Matrix3d dir = Eigen::AngleAxisd(0.5, Eigen::Vector3d(1, 1, 0.3).normalized()).toRotationMatrix();
  Volume v = test::make_volume({40, 40, 30}, Eigen::Vector3d(0.5, 0.6, 0.8), [](const Eigen::Vector3d&) { return 0.0; },
                               dir, Eigen::Vector3d(-5, -5, -5));
  const Eigen::Vector3d c = v.position_mm(20.3, 19.6, 15.2);
  burn_markers(v, {c}, 3.0, 2500, 4);
  double sum = 0;
  for (const int16_t x : v.voxels) sum += x / 2500.0;
  const double expected = 4.0 / 3.0 * std::numbers::pi * 1.5 * 1.5 * 1.5 / (0.5 * 0.6 * 0.8);
  EXPECT_NEAR(sum, expected, 0.02 * expected);
  EXPECT_EQ(v.at(20, 20, 15), 2500);
  EXPECT_EQ(v.at(2, 2, 2), 0);
}

/// An ellipsoid of soft tissue (40 HU, semi-axes 65, 85, 80 mm) in air, centred at the origin, LPS axes.
Volume synthetic_head() {
  return test::make_volume({110, 130, 150}, Eigen::Vector3d(1.5, 1.5, 1.5),
                           [](const Eigen::Vector3d& p) {
                             const double q = std::pow(p.x() / 65, 2) + std::pow(p.y() / 85, 2) + std::pow(p.z() / 80, 2);
                             return q <= 1.0 ? 40.0 : -1000.0;
                           },
                           Eigen::Matrix3d::Identity(), Eigen::Vector3d(-81.75, -96.75, -111.75));
}

TEST(SimulatePhoto, SyntheticHeadShowsTheMarkersAtTheirTruePixels) {
  const Volume ct = synthetic_head();
  SimulationOptions o;
  o.markers.count = 10;
  o.pose = {3.0, -5.0, 10.0};
  const SimulationResult r = simulate_photo(ct, o);
  ASSERT_EQ(r.markers_ct_mm.size(), 10u);
  ASSERT_EQ(r.photo.width, 3216);
  ASSERT_EQ(r.photo.height, 2136);
  // The centres lie one radius outside the ellipsoid, on its anterior (-y) half.
  for (const Eigen::Vector3d& c : r.markers_ct_mm) {
    EXPECT_LT(c.y(), 0.0);
    const double q = std::sqrt(std::pow(c.x() / 65, 2) + std::pow(c.y() / 85, 2) + std::pow(c.z() / 80, 2));
    EXPECT_GT(q, 1.0);
    EXPECT_LT(q, 1.0 + 3.5 / 65.0);
  }
  // The face centre sits on the optical axis at the distance.
  Eigen::Vector3d lo = r.markers_ct_mm[0], hi = lo;
  for (const Eigen::Vector3d& c : r.markers_ct_mm) lo = lo.cwiseMin(c), hi = hi.cwiseMax(c);
  const Eigen::Vector3d face_cam = r.R_cam_ct * (0.5 * (lo + hi)) + r.t_cam_ct_mm;
  EXPECT_LT((face_cam - Eigen::Vector3d(0, 0, 1000)).norm(), 1e-9);
  // Bright white blobs, one per visible marker: bright and neutral (lit skin is bright only where
  // red exceeds blue by far more than the noise; the background is dark).
  auto white = [&](int x, int y) { return is_white(pixel(r.photo, x, y)); };
  std::vector<std::vector<std::array<int, 2>>> found;
  for (auto& b : blobs(r.photo, white))
    if (b.size() >= 20) found.push_back(std::move(b));
  size_t visible = 0;
  for (size_t i = 0; i < r.markers_px.size(); ++i) {
    if (!r.visible[i]) continue;
    ++visible;
    const Eigen::Vector2d& px = r.markers_px[i];
    ASSERT_TRUE(px.x() >= 0 && px.y() >= 0 && px.x() < 3216 && px.y() < 2136);
    EXPECT_TRUE(white(int(px.x()), int(px.y()))) << "marker " << i << " at " << px.transpose() << " rgb "
                                                  << pixel(r.photo, int(px.x()), int(px.y()))[0] << " "
                                                  << pixel(r.photo, int(px.x()), int(px.y()))[2];
    // Centroid of the blob under it near the true position (the bright core is lit from the upper
    // left, so it sits a few pixels off the sphere's centre: a loose bound).
    for (const auto& b : found) {
      Eigen::Vector2d m = Eigen::Vector2d::Zero();
      bool has = false;
      for (const auto& p : b) {
        m += Eigen::Vector2d(p[0] + 0.5, p[1] + 0.5);
        has = has || (p[0] == int(px.x()) && p[1] == int(px.y()));
      }
      if (has) {
        EXPECT_LT((m / double(b.size()) - px).norm(), 10.0) << "marker " << i;
      }
    }
  }
  EXPECT_EQ(visible, 10u);
  EXPECT_EQ(found.size(), visible);
  // Skin between markers is not white, and the photo is noisy (neighbouring background pixels differ).
  EXPECT_LT(r.max_centre_bias_px, 0.01);
  EXPECT_GT(r.max_centre_bias_px, 0.0);
  std::printf("synthetic 3216x2136 render + read-back: %.2f s, centre bias %.5f px\n", r.render_seconds,
              r.max_centre_bias_px);
}

TEST(SimulatePhoto, WritesPhotoCtAndTruth) {
  const Volume ct = synthetic_head();
  SimulationOptions o;
  o.markers.count = 6;
  o.camera.width_px = 800;  // a smaller photo through the same lens (principal point at its centre)
  o.camera.height_px = 532;
  o.camera.f_px = 800 * 105.0 / 23.6;
  o.camera.cx_px = 400;
  o.camera.cy_px = 266;
  const SimulationResult r = simulate_photo(ct, o);
  test::TempFolder tmp;
  const std::string folder = tmp.file("sim");
  write_simulation(folder, ct, o, r);
  const Image png = read_png(folder + "/photo.png");
  EXPECT_EQ(png.width, 800);
  EXPECT_TRUE(png.rgba == r.photo.rgba);
  const Volume burnt = read_nifti(folder + "/ct_markers.nii.gz");
  ASSERT_EQ(burnt.dims, ct.dims);
  std::ifstream in(folder + "/truth.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_EQ(j["markers"].size(), 6u);
  EXPECT_DOUBLE_EQ(j["camera"]["f_px"].get<double>(), o.camera.f_px);
  for (size_t m = 0; m < 6; ++m) {
    const auto& c = j["markers"][m]["ct_mm"];
    const Eigen::Vector3d p(c[0].get<double>(), c[1].get<double>(), c[2].get<double>());
    EXPECT_LT((p - r.markers_ct_mm[m]).norm(), 1e-9);
    // The voxel nearest the centre is fully inside the 3 mm sphere only if within 1.5 - 0.75*sqrt(3)
    // mm: check the value there is well above soft tissue instead.
    const Eigen::Vector3d g = (p - burnt.origin_mm).cwiseQuotient(burnt.spacing_mm);
    const int16_t v = burnt.at(int(std::lround(g.x())), int(std::lround(g.y())), int(std::lround(g.z())));
    EXPECT_GT(v, 1000) << m;
    const Eigen::Vector3d pc = r.R_cam_ct * p + r.t_cam_ct_mm;
    EXPECT_NEAR(j["markers"][m]["px"][0].get<double>(), o.camera.cx_px + o.camera.f_px * pc.x() / pc.z(), 1e-9);
  }
  EXPECT_TRUE(j["pose"].contains("R_rel"));
}

TEST(SimulatePhoto, SampleCase) {
  OG_REQUIRE_SAMPLE(path);
  const Volume ct = read_volume(path);
  SimulationOptions o;
  o.markers.count = 12;
  o.pose = {2.0, -4.0, 8.0};
  const SimulationResult r = simulate_photo(ct, o);
  EXPECT_EQ(r.markers_ct_mm.size(), 12u);
  const char* out = std::getenv("OG_SIM_OUT");
  if (out != nullptr) write_simulation(out, ct, o, r);
  size_t bright = 0;
  for (size_t i = 0; i < r.markers_px.size(); ++i) {
    if (!r.visible[i]) continue;
    const auto p = pixel(r.photo, int(r.markers_px[i].x()), int(r.markers_px[i].y()));
    if (is_white(p)) ++bright;
  }
  size_t visible = size_t(std::count(r.visible.begin(), r.visible.end(), true));
  EXPECT_GE(visible, 8u);
  EXPECT_EQ(bright, visible);
  std::printf("sample: %zu triangles, render %.2f s, bias %.5f px, %zu/%zu visible\n", r.skin.triangle_count(),
              r.render_seconds, r.max_centre_bias_px, visible, r.markers_ct_mm.size());
}

}  // namespace
}  // namespace og::nhp

// Thick slices of a CT whose value is a known function of z: each new slice is the mean over its
// own thickness (a box profile), in closed form for a ramp and for a step.
TEST(SimulateThickSlices, EachSliceIsTheMeanOverItsThickness) {
  og::Volume ct;
  ct.dims = {3, 2, 41};
  ct.spacing_mm = Eigen::Vector3d(0.9, 0.9, 0.75);
  ct.origin_mm = Eigen::Vector3d(5, 6, 7);
  ct.voxels.resize(ct.voxel_count());
  for (int k = 0; k < 41; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 3; ++i) ct.voxels[ct.index(i, j, k)] = int16_t(10 * k);  // 10 HU per slice = 13.33 HU/mm
  const og::Volume thick = og::nhp::thick_slices(ct, 3.0);
  EXPECT_EQ(thick.dims[2], 11);  // 30 mm of slice centres, 3 mm apart
  EXPECT_EQ(thick.dims[0], 3);
  EXPECT_DOUBLE_EQ(thick.spacing_mm.z(), 3.0);
  EXPECT_EQ(thick.origin_mm, ct.origin_mm);
  // A ramp's mean over a slice is its value at the slice's centre (away from the ends).
  for (int k = 1; k < 10; ++k) EXPECT_NEAR(thick.at(1, 1, k), 10.0 * (3.0 * k / 0.75), 0.5) << k;
  // A step between thin slices 19 and 20 (linear between z = 14.25 and 15 mm): the thick slice over
  // 13.5..16.5 mm holds (1.5 mm x 1000 + 0.75 mm x 500) / 3 mm = 625 HU.
  for (int k = 0; k < 41; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 3; ++i) ct.voxels[ct.index(i, j, k)] = int16_t(k < 20 ? 0 : 1000);
  const og::Volume step = og::nhp::thick_slices(ct, 3.0);
  EXPECT_NEAR(step.at(0, 0, 5), 625.0, 0.5);
  EXPECT_EQ(step.at(0, 0, 3), 0);
  EXPECT_EQ(step.at(0, 0, 7), 1000);
  EXPECT_THROW(og::nhp::thick_slices(ct, 0.0), og::ArgumentError);
}
