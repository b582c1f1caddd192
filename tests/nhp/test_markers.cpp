// Markers in synthetic photos (supersampled discs, known centres) and synthetic CTs (supersampled
// spheres on a head), and their correspondence from a known pose.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <numeric>
#include <random>
#include <vector>

#include "engine/error.h"
#include "nhp/markers.h"
#include "nhp/simulate.h"

namespace og::nhp {
namespace {

/// A grey photo: smooth texture (its amplitude scaled by `texture`) plus Gaussian noise (sigma 2
/// grey levels).
std::vector<double> background(int w, int h, std::mt19937& rng, double texture = 1.0) {
  std::normal_distribution<double> noise(0.0, 2.0);
  std::vector<double> g(size_t(w) * size_t(h));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      g[size_t(y) * size_t(w) + size_t(x)] = 90 + texture * (20 * std::sin(x / 37.0) * std::cos(y / 53.0) + 8 * std::sin((x + y) / 11.0)) + noise(rng);
  return g;
}

/// Adds a shaded disc (a lit sphere: brighter centre), 8x8 supersampled; (cx, cy) in the
/// camera.h convention (pixel (x, y) covers [x, x+1) x [y, y+1)).
void add_disc(std::vector<double>& g, int w, int h, double cx, double cy, double R, double amp) {
  for (int y = std::max(0, int(cy - R - 2)); y < std::min(h, int(cy + R + 3)); ++y)
    for (int x = std::max(0, int(cx - R - 2)); x < std::min(w, int(cx + R + 3)); ++x) {
      double acc = 0;
      for (int sy = 0; sy < 8; ++sy)
        for (int sx = 0; sx < 8; ++sx) {
          const double r = std::hypot(x + (sx + 0.5) / 8 - cx, y + (sy + 0.5) / 8 - cy);
          if (r < R) acc += amp * (0.7 + 0.3 * std::sqrt(1 - (r / R) * (r / R)));
        }
      g[size_t(y) * size_t(w) + size_t(x)] += acc / 64;
    }
}

og::Image to_image(const std::vector<double>& g, int w, int h) {
  og::Image im;
  im.width = w, im.height = h;
  im.rgba.resize(size_t(w) * size_t(h) * 4);
  for (size_t i = 0; i < g.size(); ++i) {
    const auto v = uint8_t(std::clamp(std::lround(g[i]), 0L, 255L));
    im.rgba[4 * i] = im.rgba[4 * i + 1] = im.rgba[4 * i + 2] = v;
    im.rgba[4 * i + 3] = 255;
  }
  return im;
}

TEST(PhotoMarkers, SubPixelCentresOfDiscs) {
  std::mt19937 rng(7);
  const int w = 900, h = 600;
  auto g = background(w, h, rng);
  std::uniform_real_distribution<double> frac(0.0, 1.0), rad(6.0, 10.0);
  std::vector<Eigen::Vector3d> truth;  // cx, cy, R
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 6; ++col) {
      const Eigen::Vector3d t(80 + 140 * col + frac(rng), 80 + 140 * row + frac(rng), rad(rng));
      add_disc(g, w, h, t.x(), t.y(), t.z(), 110);
      truth.push_back(t);
    }
  PhotoMarkerParams small;  // these discs are 6-10 px: a top-hat sized for them
  small.max_radius_px = 14;
  const auto found = detect_photo_markers(to_image(g, w, h), small);
  ASSERT_EQ(found.size(), truth.size());
  double sse = 0;
  for (const auto& t : truth) {
    double best = 1e9;
    const PhotoMarker* bm = nullptr;
    for (const auto& m : found) {
      const double d = (m.centre_px - t.head<2>()).norm();
      if (d < best) best = d, bm = &m;
    }
    ASSERT_LT(best, 0.5);
    EXPECT_NEAR(bm->radius_px, t.z(), 1.0);
    EXPECT_GT(bm->score, 0.5);
    sse += best * best;
  }
  const double rms = std::sqrt(sse / double(truth.size()));
  std::printf("photo centre RMS error %.4f px over %zu discs\n", rms, truth.size());
  EXPECT_LT(rms, 0.1);
  for (size_t i = 1; i < found.size(); ++i) EXPECT_GE(found[i - 1].score, found[i].score);
}

/// Adds a shaded ellipse (semi-axes a >= b, major axis at angle th), 8x8 supersampled: the image
/// of a sphere off the optical axis.
void add_ellipse(std::vector<double>& g, int w, int h, double cx, double cy, double a, double b, double th, double amp) {
  const double c = std::cos(th), s = std::sin(th);
  for (int y = std::max(0, int(cy - a - 2)); y < std::min(h, int(cy + a + 3)); ++y)
    for (int x = std::max(0, int(cx - a - 2)); x < std::min(w, int(cx + a + 3)); ++x) {
      double acc = 0;
      for (int sy = 0; sy < 8; ++sy)
        for (int sx = 0; sx < 8; ++sx) {
          const double dx = x + (sx + 0.5) / 8 - cx, dy = y + (sy + 0.5) / 8 - cy;
          const double u = (c * dx + s * dy) / a, v = (-s * dx + c * dy) / b;
          const double rho2 = u * u + v * v;
          if (rho2 < 1) acc += amp * (0.7 + 0.3 * std::sqrt(1 - rho2));
        }
      g[size_t(y) * size_t(w) + size_t(x)] += acc / 64;
    }
}

// The centre is the fitted ellipse's, not the blob's centroid: elongated, rotated, shaded images
// at sub-pixel offsets, their semi-axes recovered, their misfit small and reported.
TEST(PhotoMarkers, EllipseFitLocatesOffAxisImages) {
  std::mt19937 rng(19);
  const int w = 1000, h = 700;
  // Half the texture: the top-hat sized for 40 px markers keeps the full texture's 11 px ridges,
  // which would join the larger images' blobs (skin is smoother at that scale).
  auto g = background(w, h, rng, 0.5);
  std::uniform_real_distribution<double> frac(0.0, 1.0), rad(14.0, 30.0), ratio(1.0, 1.25), ang(0.0, std::numbers::pi);
  struct Truth {
    Eigen::Vector2d c;
    double a, b;
  };
  std::vector<Truth> truth;
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 5; ++col) {
      const double b = rad(rng), a = b * ratio(rng);
      const Truth t{{110 + 190 * col + frac(rng), 120 + 220 * row + frac(rng)}, a, b};
      add_ellipse(g, w, h, t.c.x(), t.c.y(), t.a, t.b, ang(rng), 110);
      truth.push_back(t);
    }
  const auto found = detect_photo_markers(to_image(g, w, h));
  ASSERT_EQ(found.size(), truth.size());
  double sse = 0, sse_centroid = 0, worst_residual = 0;
  for (const auto& t : truth) {
    const auto it = std::min_element(found.begin(), found.end(), [&](const PhotoMarker& x, const PhotoMarker& y) {
      return (x.centre_px - t.c).norm() < (y.centre_px - t.c).norm();
    });
    const double e = (it->centre_px - t.c).norm();
    ASSERT_LT(e, 0.3);
    sse += e * e;
    sse_centroid += (it->centroid_px - t.c).squaredNorm();
    // The silhouette's edge lies where the rim's contrast crosses a sixth of the peak: within a
    // pixel of the true outline.
    EXPECT_NEAR(it->semi_axes_px.x(), t.a, 1.0);
    EXPECT_NEAR(it->semi_axes_px.y(), t.b, 1.0);
    EXPECT_GT(it->fit_residual_fraction, 0.0);
    EXPECT_GT(it->centre_sd_px, 0.0);
    EXPECT_LT(it->centre_sd_px, 0.05);
    worst_residual = std::max(worst_residual, it->fit_residual_fraction);
  }
  const double rms = std::sqrt(sse / double(truth.size())), rms_centroid = std::sqrt(sse_centroid / double(truth.size()));
  std::printf("ellipse fit: centre RMS %.4f px (the centroid: %.4f px), worst residual %.3f, over %zu images\n", rms, rms_centroid,
              worst_residual, truth.size());
  EXPECT_LT(rms, 0.05);
  EXPECT_LT(worst_residual, 0.1);
}

// A blob that passes the moment tests but is not a disc (a square: roundness 1, fill 0.95) misfits
// the ellipse at its corners and is left out.
TEST(PhotoMarkers, RejectsBlobsTheDiscDoesNotFit) {
  std::mt19937 rng(23);
  const int w = 500, h = 300;
  auto g = background(w, h, rng);
  add_disc(g, w, h, 120.4, 150.6, 20.0, 110);
  for (int y = 130; y < 170; ++y)
    for (int x = 340; x < 380; ++x) g[size_t(y) * size_t(w) + size_t(x)] += 110;
  const auto found = detect_photo_markers(to_image(g, w, h));
  ASSERT_EQ(found.size(), 1u);
  EXPECT_LT((found[0].centre_px - Eigen::Vector2d(120.4, 150.6)).norm(), 0.1);
  PhotoMarkerParams lax;  // with the residual test off, the square is taken for a marker
  lax.max_residual_fraction = 10;
  const auto all = detect_photo_markers(to_image(g, w, h), lax);
  ASSERT_EQ(all.size(), 2u);
  for (const auto& m : all)
    if (m.centre_px.x() > 300) {
      std::printf("square: residual %.3f (the disc: %.3f)\n", m.fit_residual_fraction, found[0].fit_residual_fraction);
      EXPECT_GT(m.fit_residual_fraction, PhotoMarkerParams{}.max_residual_fraction);
    }
}

TEST(PhotoMarkers, RejectsStreakAndLargeBrightArea) {
  std::mt19937 rng(11);
  const int w = 600, h = 400;
  auto g = background(w, h, rng);
  add_disc(g, w, h, 100.3, 300.7, 8.0, 110);
  // A bright elongated streak (5 px wide, 70 px long, oblique) and a large bright rectangle.
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double u = (x - 300) * 0.8 + (y - 100) * 0.6, v = -(x - 300) * 0.6 + (y - 100) * 0.8;
      if (std::abs(u) < 35 && std::abs(v) < 2.5) g[size_t(y) * size_t(w) + size_t(x)] += 110;
      if (x >= 380 && x < 540 && y >= 200 && y < 320) g[size_t(y) * size_t(w) + size_t(x)] += 110;
    }
  const auto found = detect_photo_markers(to_image(g, w, h));
  ASSERT_EQ(found.size(), 1u);
  EXPECT_LT((found[0].centre_px - Eigen::Vector2d(100.3, 300.7)).norm(), 0.2);
}

TEST(PhotoMarkers, RejectsBadInput) {
  EXPECT_THROW(detect_photo_markers(og::Image{}), og::ArgumentError);
  og::Image im;
  im.width = im.height = 4;
  im.rgba.assign(64, 0);
  PhotoMarkerParams p;
  p.max_radius_px = 1;
  EXPECT_THROW(detect_photo_markers(im, p), og::ArgumentError);
}

// ---------------------------------------------------------------------------------------------
// CT

struct SyntheticCt {
  og::Volume v;
  std::vector<Eigen::Vector3d> centres, normals;
};

/// Head ellipsoid (-50 HU) in air, a bone shell (1800 HU), two dense blocks inside (teeth-like),
/// eight 3 mm spheres (2500 HU) resting on the skin, partial volume by 6^3 supersampling.
SyntheticCt make_ct() {
  SyntheticCt s;
  og::Volume& v = s.v;
  v.dims = {140, 170, 180};
  v.spacing_mm = {0.6, 0.55, 0.62};
  Eigen::Matrix3d dir;  // a mirrored index order (rows anterior-going), as InVesalius stores it
  dir << 1, 0, 0, 0, -1, 0, 0, 0, 1;
  v.direction = dir;
  v.origin_mm = {-42.0, 46.0, -55.0};
  v.voxels.resize(v.voxel_count());
  const Eigen::Vector3d centre = v.position_mm(69.5, 84.5, 89.5);
  const Eigen::Vector3d axes(35, 40, 45);
  auto ell = [&](const Eigen::Vector3d& p) { return ((p - centre).array() / axes.array()).matrix().norm(); };
  const Eigen::Vector3d tooth1 = centre + Eigen::Vector3d(0, -15, -20), tooth2 = centre + Eigen::Vector3d(8, -12, -22);
  auto base = [&](const Eigen::Vector3d& p) {
    const double e = ell(p);
    if (e > 1) return -1000.0;
    if ((p - tooth1).cwiseAbs().maxCoeff() < 1.5) return 2500.0;  // 3 mm cube
    const Eigen::Vector3d d = (p - tooth2).cwiseAbs();
    if (d.x() < 1.2 && d.y() < 1.2 && d.z() < 4.0) return 2500.0;  // elongated block
    if (e > 0.8 && e < 0.88) return 1800.0;
    return -50.0;
  };
  for (int k = 0; k < v.dims[2]; ++k)
    for (int j = 0; j < v.dims[1]; ++j)
      for (int i = 0; i < v.dims[0]; ++i) v.voxels[v.index(i, j, k)] = int16_t(base(v.position_mm(i, j, k)));
  const double r = 1.5;
  const std::array<std::array<double, 2>, 8> angles{{{-50, 10}, {-20, 30}, {10, -15}, {45, 5}, {-35, -30}, {25, 35}, {0, 0}, {60, -25}}};
  for (const auto& a : angles) {
    const double az = a[0] * M_PI / 180, el = a[1] * M_PI / 180;
    const Eigen::Vector3d u(std::sin(az) * std::cos(el), -std::cos(az) * std::cos(el), std::sin(el));  // anterior = -y
    const Eigen::Vector3d ps = centre + axes.cwiseProduct(u);
    const Eigen::Vector3d n = ((ps - centre).array() / (axes.array() * axes.array())).matrix().normalized();
    const Eigen::Vector3d c = ps + r * n;
    s.centres.push_back(c);
    s.normals.push_back(n);
  }
  const Eigen::Matrix3d A = v.direction * v.spacing_mm.asDiagonal();
  const Eigen::Matrix3d Ainv = A.inverse();
  for (const auto& c : s.centres) {
    const Eigen::Vector3d cijk = Ainv * (c - v.origin_mm);
    for (int k = int(cijk.z()) - 5; k <= int(cijk.z()) + 5; ++k)
      for (int j = int(cijk.y()) - 5; j <= int(cijk.y()) + 5; ++j)
        for (int i = int(cijk.x()) - 5; i <= int(cijk.x()) + 5; ++i) {
          double acc = 0;
          for (int sk = 0; sk < 6; ++sk)
            for (int sj = 0; sj < 6; ++sj)
              for (int si = 0; si < 6; ++si) {
                const Eigen::Vector3d p = v.position_mm(i + (si + 0.5) / 6 - 0.5, j + (sj + 0.5) / 6 - 0.5, k + (sk + 0.5) / 6 - 0.5);
                acc += (p - c).norm() < r ? 2500.0 : base(p);
              }
          v.voxels[v.index(i, j, k)] = int16_t(std::lround(acc / 216));
        }
  }
  return s;
}

TEST(CtMarkers, FindsSpheresOnSkinRejectsTeethAndBone) {
  const SyntheticCt s = make_ct();
  const auto found = detect_ct_markers(s.v);
  ASSERT_EQ(found.size(), s.centres.size());
  double worst = 0;
  for (size_t t = 0; t < s.centres.size(); ++t) {
    double best = 1e9;
    const CtMarker* bm = nullptr;
    for (const auto& m : found) {
      const double d = (m.centre_ct_mm - s.centres[t]).norm();
      if (d < best) best = d, bm = &m;
    }
    EXPECT_LT(best, 0.1) << "marker " << t;
    worst = std::max(worst, best);
    EXPECT_NEAR(bm->volume_mm3, 4.0 / 3.0 * M_PI * 1.5 * 1.5 * 1.5, 6.0);
    EXPECT_GT(bm->outward_ct.dot(s.normals[t]), 0.8);
    EXPECT_GT(bm->score, 0.5);
  }
  std::printf("CT sphere-fit worst error %.4f mm\n", worst);
  // The weighted centroids alone (no fit), for comparison.
  CtMarkerParams centroid;
  centroid.sphere_diameter_mm = -1;
  double worst_centroid = 0;
  for (const auto& c : s.centres) {
    double best = 1e9;
    for (const auto& m : detect_ct_markers(s.v, centroid)) best = std::min(best, (m.centre_ct_mm - c).norm());
    worst_centroid = std::max(worst_centroid, best);
  }
  std::printf("CT centroid worst error %.4f mm\n", worst_centroid);
  // Without the skin test the 3 mm cube inside the head passes the size and shape filters: the
  // sphere fit rejects it (a cube is no sphere), and without the fit the skin test must.
  CtMarkerParams p;
  p.require_skin = false;
  std::vector<RejectedCtMarker> rejected;
  EXPECT_EQ(detect_ct_markers(s.v, p, &rejected).size(), s.centres.size());
  ASSERT_EQ(rejected.size(), 1u);
  EXPECT_NE(rejected[0].reason.find("sphere fit"), std::string::npos) << rejected[0].reason;
  p.sphere_diameter_mm = -1;
  EXPECT_EQ(detect_ct_markers(s.v, p).size(), s.centres.size() + 1);
}

// A 4 mm ceramic sphere (2500 HU) in the sample's voxels (0.957 x 0.957 x 1.5 mm), its partial
// volume made by burn_markers with 12^3 sub-samples (nhp/simulate.h, not the code under test), at
// known sub-voxel offsets; around it air, the skin it sits on (a half-space of 0 HU tangent to it),
// or bone (a 2 mm plate of 1200 HU 1.5 mm off its surface).
struct SphereCase {
  og::Volume ct;
  Eigen::Vector3d centre;
};
SphereCase sphere_case(const Eigen::Vector3d& offset_vox, int surroundings, double spacing_z = 1.5) {
  SphereCase c;
  og::Volume& v = c.ct;
  v.dims = {24, 24, spacing_z > 2 ? 10 : 16};
  v.spacing_mm = Eigen::Vector3d(0.957, 0.957, spacing_z);
  v.voxels.assign(v.voxel_count(), int16_t(-1000));
  c.centre = v.position_mm(11 + offset_vox.x(), 12 + offset_vox.y(), v.dims[2] / 2 + offset_vox.z());
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, 1.0, 0.2).normalized();  // outward from the skin
  for (int k = 0; k < v.dims[2]; ++k)
    for (int j = 0; j < v.dims[1]; ++j)
      for (int i = 0; i < v.dims[0]; ++i) {
        const double h = n.dot(v.position_mm(i, j, k) - c.centre);  // the skin plane at h = -2
        int16_t& x = v.voxels[v.index(i, j, k)];
        if (surroundings == 1 && h < -2.0) x = 0;
        if (surroundings == 2 && h < -3.5 && h > -5.5) x = 1200;
      }
  burn_markers(v, {c.centre}, 4.0, 2500, 12);
  return c;
}

TEST(CtMarkers, ASphereFitLocatesABlurredSphereToTwoHundredthsOfAMillimetre) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (int surroundings = 0; surroundings < 3; ++surroundings) {
    double worst_fit = 0, worst_centroid = 0, worst_free = 0, worst_d = 0;
    int rejected = 0;
    for (int t = 0; t < 8; ++t) {
      const Eigen::Vector3d off(u(rng), u(rng), u(rng));
      const SphereCase c = sphere_case(off, surroundings);
      CtMarkerParams centroid;
      centroid.sphere_diameter_mm = -1;
      centroid.require_skin = false;
      const auto m = detect_ct_markers(c.ct, centroid);
      if (surroundings == 2 && m.empty()) {  // joined to the bone at the threshold: not a marker
        ++rejected;
        continue;
      }
      ASSERT_EQ(m.size(), 1u) << surroundings << " " << t;
      worst_centroid = std::max(worst_centroid, (m[0].centre_ct_mm - c.centre).norm());
      const CtSphereFit known = fit_ct_marker(c.ct, m[0].centre_ct_mm, 4.0);
      const CtSphereFit free = fit_ct_marker(c.ct, m[0].centre_ct_mm, 0.0);
      if (!known.ok()) {
        ++rejected;
        continue;
      }
      worst_fit = std::max(worst_fit, (known.centre_ct_mm - c.centre).norm());
      // The SD the fit reports is small where the model holds, and not smaller than the error
      // where bone beside the marker strains it.
      if (surroundings < 2) {
        EXPECT_LT(known.centre_sd_mm, 0.02) << surroundings;
      } else {
        EXPECT_GT(known.centre_sd_mm, (known.centre_ct_mm - c.centre).norm() / 3);
      }
      if (free.ok()) {
        worst_free = std::max(worst_free, (free.centre_ct_mm - c.centre).norm());
        worst_d = std::max(worst_d, std::abs(2 * free.radius_mm - 4.0));
      }
      if (surroundings < 2) {
        EXPECT_NEAR(known.marker_hu, 2500, 60) << surroundings;
      }
    }
    std::printf("surroundings %d: sphere fit worst %.4f mm (diameter fitted: %.4f mm, diameter off %.3f mm), centroid %.4f mm, "
                "%d of 8 rejected\n",
                surroundings, worst_fit, worst_free, worst_d, worst_centroid, rejected);
    if (surroundings == 0) {
      EXPECT_EQ(rejected, 0);
      EXPECT_LT(worst_fit, 0.02);
      EXPECT_LT(worst_free, 0.02);
    } else {
      EXPECT_LT(worst_fit, 0.05) << "next to skin or bone: within 0.05 mm, or rejected";
    }
  }
}

TEST(CtMarkers, APoorSphereFitSaysWhy) {
  // A cube of 2500 HU is no sphere.
  og::Volume v;
  v.dims = {20, 20, 12};
  v.spacing_mm = Eigen::Vector3d(0.957, 0.957, 1.5);
  v.voxels.assign(v.voxel_count(), int16_t(-1000));
  for (int k = 4; k < 8; ++k)
    for (int j = 8; j < 12; ++j)
      for (int i = 8; i < 12; ++i) v.voxels[v.index(i, j, k)] = 2500;
  const CtSphereFit f = fit_ct_marker(v, v.position_mm(9.5, 9.5, 5.5), 3.0);
  EXPECT_FALSE(f.ok());
  EXPECT_NE(f.problem.find("residual"), std::string::npos) << f.problem;
  // Nothing there.
  og::Volume air = v;
  air.voxels.assign(air.voxel_count(), int16_t(-1000));
  EXPECT_FALSE(fit_ct_marker(air, air.position_mm(9.5, 9.5, 5.5), 3.0).ok());
  EXPECT_THROW(fit_ct_marker(v, Eigen::Vector3d(NAN, 0, 0), 3.0), og::ArgumentError);
}

// ---------------------------------------------------------------------------------------------
// Correspondence

struct Scene {
  std::vector<CtMarker> ct;
  std::vector<PhotoMarker> photo;
  std::vector<int> photo_of_ct;  // truth (-1 = not in the photo)
  CameraModel cam;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
};

CameraModel thesis_camera() {
  CameraModel c;
  c.width_px = 3216, c.height_px = 2136;
  c.f_px = 3216 * 105.0 / 23.6;
  c.cx_px = 1608, c.cy_px = 1068;
  return c;
}

/// Camera 1200 mm in front of the face (anterior = -y in LPS), image x = patient left, image y down
/// = inferior, turned by a small rotation.
void set_pose(Scene& s, const Eigen::Vector3d& target) {
  Eigen::Matrix3d base;
  base << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  s.R = Eigen::AngleAxisd(0.15, Eigen::Vector3d(0.3, 1, 0.2).normalized()).toRotationMatrix() * base;
  s.t = Eigen::Vector3d(5, -8, 1200) - s.R * target;
}

Eigen::Vector2d project(const Scene& s, const Eigen::Vector3d& X) {
  const Eigen::Vector3d p = s.R * X + s.t;
  return {s.cam.cx_px + s.cam.f_px * p.x() / p.z(), s.cam.cy_px + s.cam.f_px * p.y() / p.z()};
}

/// n markers on the front of an ellipsoid; the photo has them shuffled, with noise, plus extras.
Scene face_scene(int n, int extra, double noise_px, unsigned seed, int hidden = 0) {
  std::mt19937 rng(seed);
  Scene s;
  s.cam = thesis_camera();
  const Eigen::Vector3d centre(3, 20, -10), axes(70, 90, 100);
  std::uniform_real_distribution<double> az(-1.0, 1.0), el(-0.7, 0.7);
  for (int i = 0; i < n; ++i) {
    const double a = az(rng), e = el(rng);
    const Eigen::Vector3d u(std::sin(a) * std::cos(e), -std::cos(a) * std::cos(e), std::sin(e));
    CtMarker m;
    m.centre_ct_mm = centre + axes.cwiseProduct(u);
    m.outward_ct = (u.array() / axes.array()).matrix().normalized();
    s.ct.push_back(m);
  }
  set_pose(s, centre);
  std::normal_distribution<double> nz(0.0, noise_px);
  std::vector<PhotoMarker> ordered;
  for (int i = hidden; i < n; ++i) {
    PhotoMarker pm;
    pm.centre_px = project(s, s.ct[size_t(i)].centre_ct_mm) + Eigen::Vector2d(nz(rng), nz(rng));
    ordered.push_back(pm);
  }
  std::uniform_real_distribution<double> ux(1000, 2200), uy(500, 1600);
  for (int e = 0; e < extra; ++e) {
    PhotoMarker pm;
    pm.centre_px = {ux(rng), uy(rng)};
    ordered.push_back(pm);
  }
  std::vector<int> perm(ordered.size());
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);  // ordered[k] goes to photo[perm[k]]
  s.photo.resize(ordered.size());
  for (size_t k = 0; k < ordered.size(); ++k) s.photo[size_t(perm[k])] = ordered[k];
  s.photo_of_ct.assign(size_t(n), -1);
  for (int i = hidden; i < n; ++i) s.photo_of_ct[size_t(i)] = perm[size_t(i - hidden)];
  return s;
}

double rotation_error_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle() * 180 / M_PI;
}

void expect_truth(const Scene& s, const Correspondence& c) {
  ASSERT_TRUE(c.found);
  int expected = 0;
  for (int i = 0; i < int(s.ct.size()); ++i) {
    if (s.photo_of_ct[size_t(i)] < 0) continue;
    ++expected;
    const auto it = std::find_if(c.pairs.begin(), c.pairs.end(), [&](const MarkerPair& p) { return p.ct == i; });
    ASSERT_NE(it, c.pairs.end()) << "CT marker " << i << " unmatched";
    EXPECT_EQ(it->photo, s.photo_of_ct[size_t(i)]) << "CT marker " << i;
  }
  EXPECT_EQ(int(c.pairs.size()), expected);
  EXPECT_LT(rotation_error_deg(c.T_cam_ct.topLeftCorner<3, 3>(), s.R), 1.0);
  EXPECT_LT((c.T_cam_ct.topRightCorner<3, 1>() - s.t).norm(), 20.0);
}

TEST(Correspondence, RecoversShuffledOrderWithNoiseAndAFalseMarker) {
  const Scene s = face_scene(8, 1, 0.5, 3);
  const auto t0 = std::chrono::steady_clock::now();
  const Correspondence c = match_markers(s.ct, s.photo, s.cam);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("8 CT / 9 photo: %zu hypotheses, %.1f ms, rms %.3f px, second %d pairs %.2f px\n", c.hypotheses, ms,
              c.rms_px, c.second_inliers, c.second_rms_px);
  expect_truth(s, c);
  EXPECT_LT(c.rms_px, 1.5);
  EXPECT_FALSE(c.ambiguous);
}

TEST(Correspondence, TenMarkersOneHiddenTwoFalse) {
  const Scene s = face_scene(10, 2, 0.5, 5, 1);
  const auto t0 = std::chrono::steady_clock::now();
  const Correspondence c = match_markers(s.ct, s.photo, s.cam);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::printf("10 CT / 11 photo: %zu hypotheses, %.1f ms, rms %.3f px\n", c.hypotheses, ms, c.rms_px);
  expect_truth(s, c);
  EXPECT_FALSE(c.ambiguous);
}

TEST(Correspondence, SymmetricLayoutIsReportedAmbiguous) {
  Scene s;
  s.cam = thesis_camera();
  const Eigen::Vector3d centre(0, -60, 0);
  for (int i = 0; i < 6; ++i) {  // a regular hexagon in a plane facing the camera
    CtMarker m;
    m.centre_ct_mm = centre + 40 * Eigen::Vector3d(std::cos(i * M_PI / 3), 0, std::sin(i * M_PI / 3));
    m.outward_ct = Eigen::Vector3d(0, -1, 0);
    s.ct.push_back(m);
  }
  set_pose(s, centre);
  Eigen::Matrix3d base;
  base << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  s.R = base;  // frontal: the image is a regular hexagon too
  s.t = Eigen::Vector3d(0, 0, 1200) - s.R * centre;
  for (const auto& m : s.ct) {
    PhotoMarker pm;
    pm.centre_px = project(s, m.centre_ct_mm);
    s.photo.push_back(pm);
  }
  const Correspondence c = match_markers(s.ct, s.photo, s.cam);
  ASSERT_TRUE(c.found);
  EXPECT_EQ(c.pairs.size(), 6u);
  EXPECT_EQ(c.second_inliers, 6);
  EXPECT_TRUE(c.ambiguous);
}

TEST(Correspondence, ManualPairing) {
  const Scene s = face_scene(6, 1, 0.0, 9);
  std::vector<MarkerPair> pairs;
  for (int i = 0; i < 6; ++i) pairs.push_back({5 - i, s.photo_of_ct[size_t(5 - i)]});
  const Correspondence c = match_markers_manual(s.ct, s.photo, s.cam, pairs);
  ASSERT_TRUE(c.found);
  EXPECT_LT(c.rms_px, 1e-3);
  EXPECT_LT(rotation_error_deg(c.T_cam_ct.topLeftCorner<3, 3>(), s.R), 1e-3);
  EXPECT_LT((c.T_cam_ct.topRightCorner<3, 1>() - s.t).norm(), 1e-2);
  ASSERT_EQ(c.pairs.size(), 6u);
  EXPECT_EQ(c.pairs[0].ct, 0);
  auto dup = pairs;
  dup[1].photo = dup[0].photo;
  EXPECT_THROW(match_markers_manual(s.ct, s.photo, s.cam, dup), og::ArgumentError);
  EXPECT_THROW(match_markers_manual(s.ct, s.photo, s.cam, {pairs[0], pairs[1], pairs[2]}), og::ArgumentError);
  EXPECT_THROW(match_markers(std::vector<CtMarker>(s.ct.begin(), s.ct.begin() + 3), s.photo, s.cam), og::ArgumentError);
}

}  // namespace
}  // namespace og::nhp
