#include "engine/resample.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "engine/error.h"
#include "engine/parallel.h"

namespace og {

namespace {

constexpr double kMaxVoxels = 400e6;
/// How far (in old voxels) beyond the outermost voxel centres a position still counts as inside.
constexpr double kInsideTolerance = 1e-6;

void check_rotation(const Eigen::Matrix3d& R) {
  if (!R.allFinite()) throw ArgumentError("rotation R_new_ct is not finite");
  const double orthogonality_error = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthogonality_error > 1e-6) {
    std::ostringstream s;
    s << "R_new_ct is not a rotation: max |R^T R - I| = " << orthogonality_error << " (must be <= 1e-6)";
    throw ArgumentError(s.str());
  }
  if (R.determinant() < 0.0) throw ArgumentError("R_new_ct is a reflection (determinant < 0), not a rotation");
}

}  // namespace

Volume resample_rotated(const Volume& ct, const Eigen::Matrix3d& R_new_ct, double spacing_mm, int threads,
                        int16_t outside) {
  ct.validate();
  check_rotation(R_new_ct);
  if (!(std::isfinite(spacing_mm) && spacing_mm > 0.0)) {
    std::ostringstream s;
    s << "resampling spacing is " << spacing_mm << " mm (must be positive and finite)";
    throw ArgumentError(s.str());
  }

  // Bounding box, in the new frame, of the 8 corner voxel centres of the old volume.
  const Eigen::Matrix4d T_ct_ijk = ct.T_ct_ijk();
  Eigen::Vector3d q_min = Eigen::Vector3d::Constant(HUGE_VAL);
  Eigen::Vector3d q_max = Eigen::Vector3d::Constant(-HUGE_VAL);
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector4d ijk(double((c & 1) ? ct.dims[0] - 1 : 0), double((c & 2) ? ct.dims[1] - 1 : 0),
                              double((c & 4) ? ct.dims[2] - 1 : 0), 1.0);
    const Eigen::Vector3d q_new = R_new_ct * (T_ct_ijk * ijk).head<3>();
    q_min = q_min.cwiseMin(q_new);
    q_max = q_max.cwiseMax(q_new);
  }

  std::array<double, 3> n_new{};
  double count = 1.0;
  for (int a = 0; a < 3; ++a) {
    const double steps = (q_max[a] - q_min[a]) / spacing_mm;
    n_new[size_t(a)] = (std::isfinite(steps) ? std::max(0.0, std::ceil(steps - kInsideTolerance)) : HUGE_VAL) + 1.0;
    count *= n_new[size_t(a)];
  }
  if (!(count <= kMaxVoxels)) {
    std::ostringstream s;
    s << "resampled volume would have " << n_new[0] << " x " << n_new[1] << " x " << n_new[2] << " = " << count
      << " voxels at " << spacing_mm << " mm (at most 400 million)";
    throw ArgumentError(s.str());
  }

  Volume out;
  out.dims = {int(n_new[0]), int(n_new[1]), int(n_new[2])};
  out.spacing_mm = Eigen::Vector3d::Constant(spacing_mm);
  out.direction = R_new_ct.transpose();
  out.origin_mm = R_new_ct.transpose() * q_min;
  out.modality = ct.modality;
  out.series_description = ct.series_description;
  out.series_uid = ct.series_uid;
  out.source_format = ct.source_format;
  out.patient_name = ct.patient_name;
  out.patient_id = ct.patient_id;
  out.voxels.resize(out.voxel_count());

  // New voxel index -> old continuous index: c = c0 + A * ijk_new (affine).
  const Eigen::Matrix3d M_inv = (ct.direction * ct.spacing_mm.asDiagonal()).inverse();
  const Eigen::Matrix3d A = M_inv * out.direction * spacing_mm;
  const Eigen::Vector3d c0 = M_inv * (out.origin_mm - ct.origin_mm);

  const int nx = ct.dims[0], ny = ct.dims[1], nz = ct.dims[2];
  const Eigen::Vector3d c_hi(double(nx - 1), double(ny - 1), double(nz - 1));
  const long sx = 1, sy = nx, sz = long(nx) * long(ny);
  // Offsets of the 8 cell corners; a one-voxel axis uses its single layer twice.
  const long dx = nx > 1 ? sx : 0, dy = ny > 1 ? sy : 0, dz = nz > 1 ? sz : 0;
  const std::array<int, 3> last_cell{std::max(0, nx - 2), std::max(0, ny - 2), std::max(0, nz - 2)};
  const int16_t* src = ct.voxels.data();
  const int mx = out.dims[0], my = out.dims[1];
  int16_t* dst = out.voxels.data();
  const Eigen::Vector3d step_i = A.col(0);

  parallel_for(out.dims[2], 1, threads, [&](long k_begin, long k_end) {
    for (long k = k_begin; k < k_end; ++k) {
      for (int j = 0; j < my; ++j) {
        const Eigen::Vector3d c_row = c0 + A.col(1) * double(j) + A.col(2) * double(k);
        int16_t* row = dst + (size_t(k) * size_t(my) + size_t(j)) * size_t(mx);
        for (int i = 0; i < mx; ++i) {
          double c[3] = {c_row.x() + step_i.x() * i, c_row.y() + step_i.y() * i, c_row.z() + step_i.z() * i};
          bool inside = true;
          long base = 0;
          double f[3];
          for (int a = 0; a < 3; ++a) {
            if (!(c[a] >= -kInsideTolerance && c[a] <= c_hi[a] + kInsideTolerance)) inside = false;
            c[a] = std::clamp(c[a], 0.0, c_hi[a]);
            const int cell = std::min(int(c[a]), last_cell[size_t(a)]);
            f[a] = c[a] - double(cell);
            base += long(cell) * (a == 0 ? sx : a == 1 ? sy : sz);
          }
          if (!inside) {
            row[i] = outside;
            continue;
          }
          const int16_t* p = src + base;
          const double v00 = p[0] + f[0] * (p[dx] - p[0]);
          const double v10 = p[dy] + f[0] * (p[dy + dx] - p[dy]);
          const double v01 = p[dz] + f[0] * (p[dz + dx] - p[dz]);
          const double v11 = p[dz + dy] + f[0] * (p[dz + dy + dx] - p[dz + dy]);
          const double v0 = v00 + f[1] * (v10 - v00);
          const double v1 = v01 + f[1] * (v11 - v01);
          const double v = v0 + f[2] * (v1 - v0);
          row[i] = int16_t(std::floor(v + 0.5));
        }
      }
    }
  });
  return out;
}

}  // namespace og
