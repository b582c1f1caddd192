#include <gtest/gtest.h>

#include "planning/plane_fit.h"

using Eigen::Vector3d;

TEST(PlaneThroughPoints, GivesTheCentroidASuperiorUnitNormalAndACoveringRadius) {
  // Three points on z = 0.5 x + 10: normal (-0.5, 0, 1)/|..| pointing up.
  const Vector3d a(0, 0, 10), b(10, 0, 15), c(0, 10, 10);
  const auto p = og::plan::plane_through_points(a, c, b);  // clockwise from above: the normal is flipped up
  ASSERT_TRUE(p);
  EXPECT_TRUE(p->point_mm.isApprox((a + b + c) / 3.0));
  EXPECT_TRUE(p->normal.isApprox(Vector3d(-0.5, 0, 1).normalized(), 1e-12));
  for (const Vector3d& q : {a, b, c}) {
    EXPECT_NEAR(p->normal.dot(q - p->point_mm), 0.0, 1e-9);
    EXPECT_LT((q - p->point_mm).norm(), p->radius_mm);
  }
}

TEST(PlaneThroughPoints, VerticalPlanesPointPosteriorAndCollinearPointsGiveNothing) {
  const auto v = og::plan::plane_through_points({0, 0, 0}, {1, 0, 0}, {0, 0, 1});
  ASSERT_TRUE(v);
  EXPECT_TRUE(v->normal.isApprox(Vector3d(0, 1, 0)));
  EXPECT_FALSE(og::plan::plane_through_points({0, 0, 0}, {1, 1, 1}, {2, 2, 2}));
  EXPECT_FALSE(og::plan::plane_through_points({1, 2, 3}, {1, 2, 3}, {4, 5, 6}));
}
