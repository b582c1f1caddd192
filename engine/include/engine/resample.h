#pragma once
// Resampling a volume onto a rotated, isotropic grid (e.g. a CT reoriented into another frame).
//
// The result keeps world positions: a CT-frame point p has (up to interpolation) the same value in
// the old and the new volume; only the voxel grid turns. With R_new_ct mapping CT-frame vectors
// into the new frame, the new grid's i, j, k axes are the rows of R_new_ct expressed in the CT frame
// (direction = R_new_ct^T), so the grid is axis-aligned in the new frame:
//   p_ct_mm = origin_mm + R_new_ct^T * (spacing_mm * (i, j, k)),  i.e.  R_new_ct * p_ct_mm = q0 + s * ijk.
#include <Eigen/Core>
#include <cstdint>

#include "engine/volume.h"

namespace og {

/// Resamples `ct` onto a grid whose axes are the rows of R_new_ct (direction = R_new_ct^T), with
/// isotropic spacing `spacing_mm`, covering the bounding box (in the new frame) of the old volume's
/// 8 corner voxel centres; voxel (0,0,0) sits at that box's minimum corner. Values are the old
/// volume's trilinear interpolation at each new voxel's CT-frame position, rounded to the nearest
/// integer; positions beyond the old voxel centres (more than 1e-6 voxel) get `outside`. The
/// descriptive metadata (modality, description, UIDs, identifiers, source_format) is copied.
/// Runs over slices on og::parallel_for with `threads` threads (<= 0: all); the output does not
/// depend on the thread count. Throws ArgumentError when `ct` is invalid, R_new_ct is not a
/// rotation (max |R^T R - I| > 1e-6, det < 0, or not finite), spacing_mm is not positive and
/// finite, or the result would exceed 400 million voxels.
Volume resample_rotated(const Volume& ct, const Eigen::Matrix3d& R_new_ct, double spacing_mm, int threads = 0,
                        int16_t outside = -1024);

}  // namespace og
