// resample_rotated: exact cases (identity, 90 deg permutation) against closed forms, an oblique
// rotation of a smooth analytic volume within the trilinear error bound, the bounding box, the
// NIfTI round trip of the geometry, and the argument checks.
#include "engine/resample.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <random>

#include "engine/error.h"
#include "engine/volume_io.h"
#include "test_support.h"

namespace og {
namespace {

/// The test's own trilinear interpolation at CT point p (via the inverse of T_ct_ijk); NaN outside
/// the voxel centres' box.
double trilinear_at(const Volume& v, const Eigen::Vector3d& p) {
  const Eigen::Vector4d ijk = v.T_ct_ijk().inverse() * Eigen::Vector4d(p.x(), p.y(), p.z(), 1.0);
  int i0[3];
  double t[3];
  for (int a = 0; a < 3; ++a) {
    const double x = ijk[a];
    const int n = v.dims[size_t(a)];
    if (x < 0.0 || x > double(n - 1)) return std::nan("");
    i0[a] = std::min(int(std::floor(x)), n - 2);
    t[a] = x - i0[a];
  }
  double sum = 0.0;
  for (int c = 0; c < 8; ++c) {
    const int di = c & 1, dj = (c >> 1) & 1, dk = (c >> 2) & 1;
    const double w = (di ? t[0] : 1.0 - t[0]) * (dj ? t[1] : 1.0 - t[1]) * (dk ? t[2] : 1.0 - t[2]);
    sum += w * v.at(i0[0] + di, i0[1] + dj, i0[2] + dk);
  }
  return sum;
}

Volume random_volume(std::array<int, 3> n, Eigen::Vector3d spacing, Eigen::Matrix3d direction, Eigen::Vector3d origin,
                     unsigned seed) {
  Volume v = test::make_volume(n, spacing, [](const Eigen::Vector3d&) { return 0.0; }, direction, origin);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> d(-3000, 3000);
  for (auto& x : v.voxels) x = int16_t(d(rng));
  return v;
}

TEST(Resample, IdentityAtSameSpacingReproducesVoxels) {
  const Volume ct = random_volume({13, 9, 7}, Eigen::Vector3d::Constant(0.7), Eigen::Matrix3d::Identity(),
                                  Eigen::Vector3d(-20.3, 11.1, 57.9), 1);
  for (const int threads : {1, 3}) {
    const Volume r = resample_rotated(ct, Eigen::Matrix3d::Identity(), 0.7, threads);
    EXPECT_EQ(r.dims, ct.dims);
    EXPECT_LT((r.origin_mm - ct.origin_mm).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_TRUE(r.direction.isIdentity(0.0));
    EXPECT_EQ(r.spacing_mm, Eigen::Vector3d::Constant(0.7));
    EXPECT_TRUE(r.voxels == ct.voxels);
  }
}

TEST(Resample, QuarterTurnAboutZIsAPermutation) {
  // New x = CT y, new y = -CT x. Old voxel centres (a, b, c) * s (origin 0) map to q = (b, -a, c) * s,
  // so the box starts at (0, -(nx-1), 0) * s, the new dims are (ny, nx, nz) and
  // new(i, j, k) = old(nx-1-j, i, k); voxel (0,0,0) lies at CT (nx-1, 0, 0) * s.
  const int nx = 11, ny = 6, nz = 4;
  const double s = 0.5;
  const Volume ct = random_volume({nx, ny, nz}, Eigen::Vector3d::Constant(s), Eigen::Matrix3d::Identity(),
                                  Eigen::Vector3d::Zero(), 2);
  Eigen::Matrix3d R;
  R << 0, 1, 0, -1, 0, 0, 0, 0, 1;
  const Volume r = resample_rotated(ct, R, s, 2);
  ASSERT_EQ(r.dims, (std::array<int, 3>{ny, nx, nz}));
  EXPECT_LT((r.origin_mm - Eigen::Vector3d((nx - 1) * s, 0, 0)).norm(), 1e-12);
  EXPECT_LT((r.direction - R.transpose()).norm(), 1e-15);
  int mismatches = 0;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < nx; ++j)
      for (int i = 0; i < ny; ++i) mismatches += r.at(i, j, k) != ct.at(nx - 1 - j, i, k);
  EXPECT_EQ(mismatches, 0);
}

TEST(Resample, ObliqueRotationOfSmoothVolumeWithinInterpolationError) {
  // f = 100 sin(x/7) + 50 cos(y/5) + z: the Hessian is diagonal, so the second derivative along
  // any unit direction is at most K = max(100/49, 50/25). Trilinear error <= sum_a h_a^2/8 * K;
  // rounding to int16 adds 0.5 per rounding step.
  const auto f = [](const Eigen::Vector3d& p) { return 100.0 * std::sin(p.x() / 7) + 50.0 * std::cos(p.y() / 5) + p.z(); };
  Eigen::Matrix3d dir = Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, -1, 0.5).normalized()).toRotationMatrix();
  dir.col(1) = -dir.col(1);  // mirrored index order, as InVesalius stores it
  const Eigen::Vector3d h_old(0.9, 0.8, 1.5);
  const Volume ct = test::make_volume({40, 44, 30}, h_old, f, dir, Eigen::Vector3d(-15, 8, 40));
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -0.6).normalized()).toRotationMatrix();
  const double s = 0.8;
  const Volume r = resample_rotated(ct, R, s, 2, -2000);
  EXPECT_LT((r.direction - R.transpose()).norm(), 1e-15);

  const double K = 100.0 / 49.0;
  const double old_err = h_old.squaredNorm() / 8.0 * K + 0.5;  // old trilinear vs f
  const double new_interp = 3.0 * s * s / 8.0 * K;
  const double tol = old_err + 0.5 + new_interp + old_err;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int tested = 0;
  double worst = 0.0;
  // Points at least one new cell diagonal (s sqrt 3) inside the old box, so that all 8 new voxels
  // around them are inside too (nearer the border they rightly mix in `outside`).
  const Eigen::Vector3d border = (s * std::sqrt(3.0) * 1.01) * h_old.cwiseInverse();
  const Eigen::Vector3d span = Eigen::Vector3d(39, 43, 29) - 2 * border;
  for (int n = 0; n < 20000; ++n) {
    const Eigen::Vector3d ijk = border + Eigen::Vector3d(u(rng), u(rng), u(rng)).cwiseProduct(span);
    const Eigen::Vector3d p = ct.position_mm(ijk.x(), ijk.y(), ijk.z());
    const double a = trilinear_at(ct, p), b = trilinear_at(r, p);
    ASSERT_FALSE(std::isnan(b)) << "the resampled grid does not cover an old point";
    worst = std::max(worst, std::abs(a - b));
    ++tested;
  }
  EXPECT_EQ(tested, 20000);
  EXPECT_LE(worst, tol) << "tolerance " << tol;
  EXPECT_GT(worst, 0.0);

  // Every new voxel clearly outside the old centres' box holds `outside`; clearly inside, never.
  const Eigen::Matrix4d T_ijk_ct = ct.T_ct_ijk().inverse();
  int outside_wrong = 0, inside_wrong = 0, outside_count = 0;
  for (int k = 0; k < r.dims[2]; ++k)
    for (int j = 0; j < r.dims[1]; ++j)
      for (int i = 0; i < r.dims[0]; ++i) {
        const Eigen::Vector3d p = r.position_mm(i, j, k);
        const Eigen::Vector3d c = (T_ijk_ct * Eigen::Vector4d(p.x(), p.y(), p.z(), 1)).head<3>();
        const Eigen::Vector3d hi(39, 43, 29);
        const double margin = std::min((c - hi).maxCoeff() * -1.0, c.minCoeff());  // > 0 inside
        if (margin < -1e-3) {
          ++outside_count;
          outside_wrong += r.at(i, j, k) != -2000;
        } else if (margin > 1e-3) {
          inside_wrong += r.at(i, j, k) == -2000;
        }
      }
  EXPECT_GT(outside_count, 0);
  EXPECT_EQ(outside_wrong, 0);
  EXPECT_EQ(inside_wrong, 0);
}

TEST(Resample, GridIsTheTightBoundingBoxOfTheOldVolume) {
  Eigen::Matrix3d dir = Eigen::AngleAxisd(-0.9, Eigen::Vector3d(2, 1, 1).normalized()).toRotationMatrix();
  const Volume ct = random_volume({20, 17, 9}, Eigen::Vector3d(0.6, 0.6, 2.0), dir, Eigen::Vector3d(3, -4, 5), 3);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(1.1, Eigen::Vector3d(-1, 0.2, 0.7).normalized()).toRotationMatrix();
  const double s = 0.75;
  const Volume r = resample_rotated(ct, R, s);
  // In the new frame the grid spans [q0, q0 + s (dims-1)]; brute force over the 8 corners.
  const Eigen::Vector3d q0 = R * r.origin_mm;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d q = R * ct.position_mm((c & 1) * 19.0, ((c >> 1) & 1) * 16.0, ((c >> 2) & 1) * 8.0);
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(q0[a], lo[a], 1e-9) << a;
    EXPECT_GE(q0[a] + s * (r.dims[size_t(a)] - 1) + 1e-9, hi[a]) << a;   // covers
    EXPECT_LT(q0[a] + s * (r.dims[size_t(a)] - 2), hi[a]) << a;          // not a voxel more
  }
  EXPECT_EQ(r.voxels.size(), r.voxel_count());
}

TEST(Resample, NiftiRoundTripKeepsGeometry) {
  test::TempFolder tmp;
  const Volume ct = random_volume({12, 10, 8}, Eigen::Vector3d(0.5, 0.5, 1.0), Eigen::Matrix3d::Identity(),
                                  Eigen::Vector3d(-3, 2, 1), 4);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.35, Eigen::Vector3d(0.2, 1, 0.4).normalized()).toRotationMatrix();
  const Volume r = resample_rotated(ct, R, 0.6);
  const std::string path = tmp.file("nhp.nii.gz");
  write_nifti(r, path);
  const Volume back = read_nifti(path);
  EXPECT_EQ(back.dims, r.dims);
  EXPECT_LT((back.spacing_mm - r.spacing_mm).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((back.origin_mm - r.origin_mm).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_LT((back.direction - R.transpose()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_TRUE(back.voxels == r.voxels);
}

TEST(Resample, RejectsBadArguments) {
  const Volume ct = random_volume({4, 4, 4}, Eigen::Vector3d::Ones(), Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero(), 5);
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  EXPECT_NE(test::argument_error_of([&] { resample_rotated(ct, 1.01 * I, 1.0); }).find("not a rotation"), std::string::npos);
  Eigen::Matrix3d mirror = I;
  mirror(0, 0) = -1;
  EXPECT_NE(test::argument_error_of([&] { resample_rotated(ct, mirror, 1.0); }).find("reflection"), std::string::npos);
  Eigen::Matrix3d nan_r = I;
  nan_r(1, 2) = std::nan("");
  test::argument_error_of([&] { resample_rotated(ct, nan_r, 1.0); });
  for (const double s : {0.0, -1.0, std::nan(""), HUGE_VAL})
    EXPECT_NE(test::argument_error_of([&] { resample_rotated(ct, I, s); }).find("spacing"), std::string::npos) << s;
  // Centres span 3 mm: at 0.004 mm, (3 / 0.004 + 1)^3 = 751^3 = 424 M voxels > 400 M.
  EXPECT_NE(test::argument_error_of([&] { resample_rotated(ct, I, 0.004); }).find("400 million"), std::string::npos);
  Volume broken = ct;
  broken.voxels.pop_back();
  test::argument_error_of([&] { resample_rotated(broken, I, 1.0); });
  // A slightly non-orthogonal but within-tolerance matrix is accepted.
  Eigen::Matrix3d almost = I;
  almost(0, 1) = 1e-7;
  EXPECT_NO_THROW(resample_rotated(ct, almost, 1.0));
}

}  // namespace
}  // namespace og
