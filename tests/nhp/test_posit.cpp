// POSIT, the coplanar fallback, the LM refinement with its covariance, and the NHP frame.
#include "engine/error.h"
#include "nhp/camera.h"
#include "nhp/nhp_frame.h"
#include "nhp/posit.h"

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

namespace og::nhp {
namespace {

constexpr double kPi = std::numbers::pi;

CameraModel thesis_camera() {
  return CameraModel::from_lens(kThesisImageWidth_px, kThesisImageHeight_px, kThesisFocal_mm, kThesisSensorWidth_mm);
}

/// 8 face-like markers in the CT frame (LPS, mm): 120 x 55 x 100 mm (x, y, z).
std::vector<Eigen::Vector3d> face_markers_ct() {
  return {{-60, -5, 15},  {60, -5, 15},   {-40, -35, 50}, {40, -35, 50},
          {0, -60, 10},   {-30, -40, -30}, {30, -40, -30}, {0, -45, -50}};
}

/// Hand-written rotations about the NHP axes (independent of compose_head_angles).
Eigen::Matrix3d Rx(double deg) {
  const double c = std::cos(deg * kPi / 180), s = std::sin(deg * kPi / 180);
  Eigen::Matrix3d m;
  m << 1, 0, 0, 0, c, -s, 0, s, c;
  return m;
}
Eigen::Matrix3d Ry(double deg) {
  const double c = std::cos(deg * kPi / 180), s = std::sin(deg * kPi / 180);
  Eigen::Matrix3d m;
  m << c, 0, s, 0, 1, 0, -s, 0, c;
  return m;
}
Eigen::Matrix3d Rz(double deg) {
  const double c = std::cos(deg * kPi / 180), s = std::sin(deg * kPi / 180);
  Eigen::Matrix3d m;
  m << c, -s, 0, s, c, 0, 0, 0, 1;
  return m;
}

/// The photo of a head whose CT axes sit in the world (NHP) frame as R_world_anat, taken by a level
/// camera 1 m in front of it: the true camera pose of the CT frame.
Pose photo_pose(const Eigen::Matrix3d& R_world_anat) {
  Eigen::Matrix3d R_cam_world;  // camera x = world -x (right), y = world -z, z = world -y
  R_cam_world << -1, 0, 0, 0, 0, -1, 0, -1, 0;
  const Eigen::Matrix3d R_anat_ct_ref = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  const Eigen::Vector3d camera_world_mm(0, 1000, 0);  // 1 m anterior of the head
  Pose pose;
  pose.R_cam_obj = R_cam_world * R_world_anat * R_anat_ct_ref;
  pose.t_cam_obj_mm = -R_cam_world * camera_world_mm;
  return pose;
}

std::vector<Eigen::Vector2d> project_all(const CameraModel& c, const Pose& pose, const std::vector<Eigen::Vector3d>& pts) {
  std::vector<Eigen::Vector2d> uv;
  for (const auto& p : pts) uv.push_back(project_distorted(c, pose.apply(p)));
  return uv;
}

double rotation_error_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle() * 180 / kPi;
}

TEST(NhpPosit, ExactDataConverges) {
  const CameraModel camera = thesis_camera();
  const Pose truth = photo_pose(Rz(4) * Rx(-5) * Ry(3));
  const auto object = face_markers_ct();
  const auto image = project_all(camera, truth, object);
  for (const auto& uv : image) {  // the markers are in the picture
    EXPECT_GT(uv.x(), 0);
    EXPECT_LT(uv.x(), camera.width_px);
    EXPECT_GT(uv.y(), 0);
    EXPECT_LT(uv.y(), camera.height_px);
  }
  const PositResult r = posit(object, image, camera);
  EXPECT_EQ(r.method, PositMethod::posit);
  EXPECT_TRUE(r.converged) << r.message;
  EXPECT_GT(r.iterations, 1);
  EXPECT_LT(r.iterations, 50);
  EXPECT_LT(rotation_error_deg(r.pose.R_cam_obj, truth.R_cam_obj), 1e-6);
  EXPECT_LT((r.pose.t_cam_obj_mm - truth.t_cam_obj_mm).norm(), 1e-5);
  EXPECT_NEAR(r.pose.R_cam_obj.determinant(), 1.0, 1e-12);
  std::printf("POSIT exact: %d iterations, rotation error %.3g deg\n", r.iterations,
              rotation_error_deg(r.pose.R_cam_obj, truth.R_cam_obj));
}

TEST(NhpPosit, ExactDataWithDistortion) {
  CameraModel camera = thesis_camera();
  camera.distortion = {0.3, -1.0, 0.0005, -0.0005, 0};
  const Pose truth = photo_pose(Rz(-10) * Rx(8) * Ry(-6));
  const auto object = face_markers_ct();
  const auto image = project_all(camera, truth, object);
  const PositResult r = posit(object, image, camera);
  EXPECT_LT(rotation_error_deg(r.pose.R_cam_obj, truth.R_cam_obj), 1e-5);
  const RefinedPose refined = refine_pose(object, image, camera, r.pose);
  EXPECT_LT(rotation_error_deg(refined.pose.R_cam_obj, truth.R_cam_obj), 1e-6);
  EXPECT_LT(refined.rms_px, 1e-6);
}

TEST(NhpPosit, NoiseComparedWithSolvePnP) {
  const CameraModel camera = thesis_camera();
  const Pose truth = photo_pose(Rz(4) * Rx(-5) * Ry(3));
  const auto object = face_markers_ct();
  const auto exact = project_all(camera, truth, object);
  const cv::Mat K = (cv::Mat_<double>(3, 3) << camera.f_px, 0, camera.cx_px, 0, camera.f_px, camera.cy_px, 0, 0, 1);
  std::vector<cv::Point3d> object_cv;
  for (const auto& p : object) object_cv.emplace_back(p.x(), p.y(), p.z());

  std::mt19937 rng(12345);
  std::normal_distribution<double> noise(0.0, 0.5);
  const int trials = 200;
  double sum_posit = 0, sum_refined = 0, sum_pnp = 0;
  Eigen::Vector3d sum_angles = Eigen::Vector3d::Zero(), sum_sq = Eigen::Vector3d::Zero(), sum_sd = Eigen::Vector3d::Zero();
  for (int trial = 0; trial < trials; ++trial) {
    std::vector<Eigen::Vector2d> image = exact;
    std::vector<cv::Point2d> image_cv;
    for (auto& uv : image) {
      uv += Eigen::Vector2d(noise(rng), noise(rng));
      image_cv.emplace_back(uv.x(), uv.y());
    }
    const PositResult p = posit(object, image, camera);
    const RefinedPose refined = refine_pose(object, image, camera, p.pose);
    cv::Mat rvec, tvec, R_cv;
    ASSERT_TRUE(cv::solvePnP(object_cv, image_cv, K, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_ITERATIVE));
    cv::Rodrigues(rvec, R_cv);
    Eigen::Matrix3d R_pnp;
    cv::cv2eigen(R_cv, R_pnp);
    sum_posit += rotation_error_deg(p.pose.R_cam_obj, truth.R_cam_obj);
    sum_refined += rotation_error_deg(refined.pose.R_cam_obj, truth.R_cam_obj);
    sum_pnp += rotation_error_deg(R_pnp, truth.R_cam_obj);
    const HeadAngles a = nhp_angles(refined.pose.R_cam_obj);
    const Eigen::Vector3d v(a.roll_deg, a.pitch_deg, a.yaw_deg);
    sum_angles += v;
    sum_sq += v.cwiseProduct(v);
    sum_sd += refined.sd_roll_pitch_yaw_deg;
    ASSERT_EQ(refined.residuals_px.size(), object.size());
    double sse = 0;
    for (double r : refined.residuals_px) sse += r * r;
    EXPECT_NEAR(refined.rms_px, std::sqrt(sse / double(object.size())), 1e-12);
  }
  const double mean_posit = sum_posit / trials, mean_refined = sum_refined / trials, mean_pnp = sum_pnp / trials;
  std::printf("mean rotation error over %d trials, 0.5 px noise: POSIT %.4f deg, refined %.4f deg, solvePnP %.4f deg\n",
              trials, mean_posit, mean_refined, mean_pnp);
  EXPECT_LE(mean_refined, mean_pnp * 1.05);
  EXPECT_LE(mean_refined, mean_posit);

  const Eigen::Vector3d mean = sum_angles / trials;
  const Eigen::Vector3d empirical_sd = ((sum_sq / trials - mean.cwiseProduct(mean)) * trials / (trials - 1)).cwiseSqrt();
  const Eigen::Vector3d predicted_sd = sum_sd / trials;
  std::printf("roll/pitch/yaw SD: empirical %.4f %.4f %.4f deg, covariance %.4f %.4f %.4f deg\n", empirical_sd[0],
              empirical_sd[1], empirical_sd[2], predicted_sd[0], predicted_sd[1], predicted_sd[2]);
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(predicted_sd[k], 1.5 * empirical_sd[k]) << k;
    EXPECT_GT(predicted_sd[k], empirical_sd[k] / 1.5) << k;
  }
  // The truth's angles are the mean's (unbiased to well within the SD).
  EXPECT_NEAR(mean[0], 3, 3 * empirical_sd[0] / std::sqrt(trials) + 1e-3);
  EXPECT_NEAR(mean[1], -5, 3 * empirical_sd[1] / std::sqrt(trials) + 1e-3);
  EXPECT_NEAR(mean[2], 4, 3 * empirical_sd[2] / std::sqrt(trials) + 1e-3);
}

TEST(NhpPosit, CoplanarUsesIppe) {
  const CameraModel camera = thesis_camera();
  const Pose truth = photo_pose(Rz(12) * Rx(20) * Ry(-7));
  // A tilted plane: z = 0.3 x - 0.2 y + 5.
  std::vector<Eigen::Vector3d> object;
  for (const auto& [x, y] : std::vector<std::pair<double, double>>{{-50, -10}, {50, -20}, {40, 30}, {-45, 25}, {5, 0}, {-10, 40}})
    object.emplace_back(x, y, 0.3 * x - 0.2 * y + 5);
  const auto image = project_all(camera, truth, object);
  const PositResult r = posit(object, image, camera);
  EXPECT_EQ(r.method, PositMethod::ippe_coplanar);
  EXPECT_NE(r.message.find("IPPE"), std::string::npos) << r.message;
  EXPECT_NE(r.message.find("coplanar"), std::string::npos) << r.message;
  EXPECT_LT(rotation_error_deg(r.pose.R_cam_obj, truth.R_cam_obj), 1e-6);
  EXPECT_LT((r.pose.t_cam_obj_mm - truth.t_cam_obj_mm).norm(), 1e-4);
  PositOptions strict;
  strict.coplanar_fallback = false;
  EXPECT_THROW(posit(object, image, camera, strict), ArgumentError);
}

TEST(NhpPosit, BadInputsThrow) {
  const CameraModel camera = thesis_camera();
  const Pose truth = photo_pose(Eigen::Matrix3d::Identity());
  auto object = face_markers_ct();
  auto image = project_all(camera, truth, object);
  const std::vector<Eigen::Vector3d> three(object.begin(), object.begin() + 3);
  const std::vector<Eigen::Vector2d> three_uv(image.begin(), image.begin() + 3);
  EXPECT_THROW(posit(three, three_uv, camera), ArgumentError);
  EXPECT_THROW(refine_pose(three, three_uv, camera, truth), ArgumentError);
  EXPECT_THROW(posit(object, three_uv, camera), ArgumentError);
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 5; ++i) line.emplace_back(10.0 * i, -5.0 * i, 2.0 * i);
  EXPECT_THROW(posit(line, project_all(camera, truth, line), camera), ArgumentError);
  image[2].x() = std::nan("");
  EXPECT_THROW(posit(object, image, camera), ArgumentError);
  CameraModel bad = camera;
  bad.f_px = -1;
  EXPECT_THROW(posit(object, project_all(camera, truth, object), bad), ArgumentError);
}

// ---- The NHP frame ----

TEST(NhpFrame, MatrixIsARotationAndFacingLevelGivesCtAxes) {
  EXPECT_NEAR(R_nhp_cam().determinant(), 1.0, 1e-15);
  EXPECT_TRUE((R_nhp_cam() * R_nhp_cam().transpose()).isIdentity(1e-15));
  // A level patient facing the camera: patient left (+x_ct) = image right (+x_cam), superior (+z_ct)
  // = image up (-y_cam), posterior (+y_ct) = away from the camera (+z_cam).
  Eigen::Matrix3d R_cam_ct;
  R_cam_ct << 1, 0, 0, 0, 0, -1, 0, 1, 0;
  const Eigen::Matrix3d expected = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  EXPECT_TRUE(R_nhp_ct(R_cam_ct).isApprox(expected, 1e-15));
  const HeadAngles a = nhp_angles(R_cam_ct);
  EXPECT_NEAR(a.roll_deg, 0, 1e-12);
  EXPECT_NEAR(a.pitch_deg, 0, 1e-12);
  EXPECT_NEAR(a.yaw_deg, 0, 1e-12);
}

TEST(NhpFrame, ComposeMatchesHandWrittenAndRoundTrips) {
  EXPECT_TRUE(compose_head_angles({7, -11, 23}).isApprox(Rz(23) * Rx(-11) * Ry(7), 1e-14));
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> any(-179, 179), pitch(-89, 89);
  for (int i = 0; i < 1000; ++i) {
    const HeadAngles a{any(rng), pitch(rng), any(rng)};
    const HeadAngles b = decompose_head_angles(compose_head_angles(a));
    EXPECT_NEAR(a.roll_deg, b.roll_deg, 1e-9);
    EXPECT_NEAR(a.pitch_deg, b.pitch_deg, 1e-9);
    EXPECT_NEAR(a.yaw_deg, b.yaw_deg, 1e-9);
    const Eigen::Matrix3d R = Eigen::Quaterniond::UnitRandom().toRotationMatrix();
    EXPECT_TRUE(compose_head_angles(decompose_head_angles(R)).isApprox(R, 1e-12));
  }
}

TEST(NhpFrame, SignsOfTheAngles) {
  const Eigen::Vector3d superior_ct(0, 0, 100), anterior_ct(0, -100, 0);
  // roll > 0: the top of the head tilts toward the patient's right (+x NHP).
  EXPECT_GT((compose_head_angles({10, 0, 0}) * og::R_anat_lps() * superior_ct).x(), 10);
  // pitch > 0: the face turns up (anterior -> +z NHP).
  EXPECT_GT((compose_head_angles({0, 10, 0}) * og::R_anat_lps() * anterior_ct).z(), 10);
  // yaw > 0: the face turns toward the patient's left (-x NHP).
  EXPECT_LT((compose_head_angles({0, 0, 10}) * og::R_anat_lps() * anterior_ct).x(), -10);
}

TEST(NhpFrame, PureRollOfTheHeadFromAPhoto) {
  const CameraModel camera = thesis_camera();
  for (double roll_deg : {-8.0, 2.5, 7.0}) {
    const Pose truth = photo_pose(Ry(roll_deg));
    const auto object = face_markers_ct();
    const PositResult r = posit(object, project_all(camera, truth, object), camera);
    const HeadAngles a = nhp_angles(r.pose.R_cam_obj);
    EXPECT_NEAR(a.roll_deg, roll_deg, 1e-6);
    EXPECT_NEAR(a.pitch_deg, 0, 1e-6);
    EXPECT_NEAR(a.yaw_deg, 0, 1e-6);
  }
  const Pose truth = photo_pose(Rz(-6) * Rx(9) * Ry(4));
  const auto object = face_markers_ct();
  const HeadAngles a = nhp_angles(posit(object, project_all(camera, truth, object), camera).pose.R_cam_obj);
  EXPECT_NEAR(a.roll_deg, 4, 1e-6);
  EXPECT_NEAR(a.pitch_deg, 9, 1e-6);
  EXPECT_NEAR(a.yaw_deg, -6, 1e-6);
}

// Each "case" has its own CT marker errors (0.1 mm per axis, as a sphere fit's SD says) and each
// photograph 0.1 px of image noise: the SD refine_pose reports with the markers' SDs is the spread
// of the solved angles over cases, and its object part is most of it.
TEST(NhpPosit, TheReportedSdPropagatesTheCtMarkersNoiseToo) {
  const CameraModel camera = thesis_camera();
  const Pose truth = photo_pose(Rz(4) * Rx(-5) * Ry(3));
  const auto object = face_markers_ct();
  const auto exact = project_all(camera, truth, object);
  std::mt19937 rng(777);
  std::normal_distribution<double> px(0.0, 0.1), mm(0.0, 0.1);
  const int trials = 300;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero(), sum_sq = Eigen::Vector3d::Zero(), sum_sd = Eigen::Vector3d::Zero(),
                  sum_sd_plain = Eigen::Vector3d::Zero(), sum_obj = Eigen::Vector3d::Zero(), sum_img = Eigen::Vector3d::Zero();
  for (int t = 0; t < trials; ++t) {
    std::vector<Eigen::Vector3d> ct = object;
    for (auto& p : ct) p += Eigen::Vector3d(mm(rng), mm(rng), mm(rng));
    std::vector<Eigen::Vector2d> image = exact;
    for (auto& uv : image) uv += Eigen::Vector2d(px(rng), px(rng));
    const PositResult p = posit(ct, image, camera);
    RefineOptions o;
    o.object_sd_mm.assign(ct.size(), 0.1);
    const RefinedPose r = refine_pose(ct, image, camera, p.pose, o);
    const RefinedPose plain = refine_pose(ct, image, camera, p.pose);
    const HeadAngles a = nhp_angles(r.pose.R_cam_obj);
    const Eigen::Vector3d v(a.roll_deg, a.pitch_deg, a.yaw_deg);
    sum += v;
    sum_sq += v.cwiseProduct(v);
    sum_sd += r.sd_roll_pitch_yaw_deg;
    sum_sd_plain += plain.sd_roll_pitch_yaw_deg;
    sum_obj += r.sd_object_part_deg;
    sum_img += r.sd_image_part_deg;
  }
  const Eigen::Vector3d mean = sum / trials;
  const Eigen::Vector3d empirical = ((sum_sq / trials - mean.cwiseProduct(mean)) * trials / (trials - 1)).cwiseSqrt();
  const Eigen::Vector3d reported = sum_sd / trials, plain = sum_sd_plain / trials;
  std::printf("over %d cases: empirical SD %.4f %.4f %.4f deg; reported %.4f %.4f %.4f (object part %.4f %.4f %.4f, image "
              "part %.4f %.4f %.4f); residual-only %.4f %.4f %.4f\n",
              trials, empirical[0], empirical[1], empirical[2], reported[0], reported[1], reported[2], sum_obj[0] / trials,
              sum_obj[1] / trials, sum_obj[2] / trials, sum_img[0] / trials, sum_img[1] / trials, sum_img[2] / trials,
              plain[0], plain[1], plain[2]);
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(reported[k], 1.3 * empirical[k]) << k;
    EXPECT_GT(reported[k], empirical[k] / 1.3) << k;
    EXPECT_GT(sum_obj[k], sum_img[k]) << k;
  }
  // Object SDs of the wrong count are an error.
  RefineOptions bad;
  bad.object_sd_mm = {0.1};
  EXPECT_THROW(refine_pose(object, exact, camera, truth, bad), og::ArgumentError);
}

}  // namespace
}  // namespace og::nhp
