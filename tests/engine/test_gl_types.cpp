// The one place the renderer turns Eigen into GLM (engine/render/gl_types.h): element (r, c) of an
// Eigen matrix is GLM's m[c][r] (both column-major), and products agree with Eigen's own.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "../../engine/render/gl_types.h"

TEST(GlTypes, EigenMatricesAndVectorsBecomeTheSameGlmValues) {
  Eigen::Matrix4f m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = float(10 * r + c) + 0.25f;  // not symmetric: a transposition shows
  const glm::mat4 g = og::gfx::to_glm(m);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) EXPECT_EQ(g[c][r], m(r, c)) << r << "," << c;
  const Eigen::Matrix3f m3 = Eigen::AngleAxisf(0.3f, Eigen::Vector3f(1, 2, 3).normalized()).toRotationMatrix();
  const glm::mat3 g3 = og::gfx::to_glm(m3);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) EXPECT_EQ(g3[c][r], m3(r, c));
  // A point through both: the same result to float rounding.
  const Eigen::Vector4f p(1.5f, -2.0f, 3.25f, 1.0f);
  const Eigen::Vector4f e = m * p;
  const glm::vec4 q = g * og::gfx::to_glm(p);
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(q[i], e[i], 1e-4f * std::abs(e[i]));
  const glm::vec3 v = og::gfx::to_glm(Eigen::Vector3f(7, 8, 9));
  EXPECT_EQ(v.x, 7.0f);
  EXPECT_EQ(v.z, 9.0f);
}
