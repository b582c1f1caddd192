#pragma once
// Small helpers shared by the engine tests: synthetic volumes and the sample case.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <string>

#include "engine/paths.h"
#include "engine/volume.h"

namespace og::test {

/// A volume of dims n with values round(scale * f(p_mm)) clamped to int16, where p_mm is the voxel's
/// position through the given spacing/origin/direction.
inline Volume make_volume(std::array<int, 3> n, Eigen::Vector3d spacing, const std::function<double(const Eigen::Vector3d&)>& f,
                          Eigen::Matrix3d direction = Eigen::Matrix3d::Identity(),
                          Eigen::Vector3d origin = Eigen::Vector3d::Zero()) {
  Volume v;
  v.dims = n;
  v.spacing_mm = spacing;
  v.direction = direction;
  v.origin_mm = origin;
  v.voxels.resize(v.voxel_count());
  for (int k = 0; k < n[2]; ++k)
    for (int j = 0; j < n[1]; ++j)
      for (int i = 0; i < n[0]; ++i) {
        const double x = f(v.position_mm(i, j, k));
        v.voxels[v.index(i, j, k)] = int16_t(std::lround(std::clamp(x, -32768.0, 32767.0)));
      }
  return v;
}

/// Path of the sample case; fails the calling test, saying how to install it, when it is missing.
#define OG_REQUIRE_SAMPLE(var)                                                                     \
  const std::string var = og::sample_case_path();                                                  \
  if (!std::filesystem::exists(var)) GTEST_FAIL() << "sample case missing at " << var              \
                                                  << ": run tools/fetch-sample.sh"

}  // namespace og::test
