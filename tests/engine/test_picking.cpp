// og::Picker against geometry computed here, independently of Embree: ico-spheres whose hits must
// lie where the closed-form ray-sphere intersection says (within the tessellation's own bound),
// and a brute-force Möller–Trumbore over every triangle (double precision) that the picker must
// match exactly. Instances, visibility, removal and updates are checked the same way.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "engine/error.h"
#include "engine/mesh.h"
#include "engine/mesh_ops.h"
#include "engine/picking.h"

namespace {

/// og::make_icosphere(levels, r, c): every vertex on the sphere (to float rounding), every triangle
/// counter-clockwise seen from outside, which is checked here as well.
og::Mesh ico_sphere(float r, const Eigen::Vector3f& c, int levels) {
  og::Mesh m = og::make_icosphere(levels, r, c);
  for (const auto& f : m.triangles) {  // outward orientation, checked once here
    const Eigen::Vector3f a = m.positions_mm[f[0]], b = m.positions_mm[f[1]], d = m.positions_mm[f[2]];
    EXPECT_GT((b - a).cross(d - a).dot((a + b + d) / 3.0f - c), 0.0f);
  }
  return m;
}

/// Largest circumradius of the mesh's triangles: with all vertices on the sphere of radius R, every
/// point of the mesh is at a distance in [sqrt(R^2 - rho^2), R] from the centre.
double max_circumradius(const og::Mesh& m) {
  double rho = 0;
  for (const auto& f : m.triangles) {
    const Eigen::Vector3d a = m.positions_mm[f[0]].cast<double>(), b = m.positions_mm[f[1]].cast<double>(),
                          c = m.positions_mm[f[2]].cast<double>();
    const double la = (b - c).norm(), lb = (c - a).norm(), lc = (a - b).norm();
    const double area2 = (b - a).cross(c - a).norm();  // twice the area
    rho = std::max(rho, la * lb * lc / (2.0 * area2));
  }
  return rho;
}

/// Entry distance of the ray into the sphere (c, r), if it enters ahead of the origin.
std::optional<double> ray_sphere(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& c, double r) {
  const Eigen::Vector3d oc = o - c;
  const double b = oc.dot(d), cc = oc.squaredNorm() - r * r;
  const double disc = b * b - cc;
  if (disc < 0) return std::nullopt;
  const double t = -b - std::sqrt(disc);
  if (t < 0) return std::nullopt;
  return t;
}

struct BruteHit {
  double t;
  uint32_t triangle;
  double u, v;
  double edge;  ///< smallest barycentric coordinate: how far inside the triangle the hit is
};

/// Nearest hit over all triangles (Möller–Trumbore in double, both faces), with an optional
/// transform applied to the vertices first.
std::optional<BruteHit> brute_force(const og::Mesh& m, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                                    const Eigen::Matrix4d& T = Eigen::Matrix4d::Identity()) {
  std::optional<BruteHit> best;
  auto world = [&](uint32_t i) {
    return Eigen::Vector3d((T * m.positions_mm[i].cast<double>().homogeneous()).head<3>());
  };
  for (uint32_t k = 0; k < m.triangles.size(); ++k) {
    const auto& f = m.triangles[k];
    const Eigen::Vector3d v0 = world(f[0]), v1 = world(f[1]), v2 = world(f[2]);
    const Eigen::Vector3d e1 = v1 - v0, e2 = v2 - v0;
    const Eigen::Vector3d pv = d.cross(e2);
    const double det = e1.dot(pv);
    if (std::abs(det) < 1e-18) continue;
    const double inv = 1.0 / det;
    const Eigen::Vector3d tv = o - v0;
    const double u = tv.dot(pv) * inv;
    if (u < 0 || u > 1) continue;
    const Eigen::Vector3d qv = tv.cross(e1);
    const double v = d.dot(qv) * inv;
    if (v < 0 || u + v > 1) continue;
    const double t = e2.dot(qv) * inv;
    if (t <= 0) continue;
    if (!best || t < best->t) best = BruteHit{t, k, u, v, std::min({u, v, 1.0 - u - v})};
  }
  return best;
}

Eigen::Vector3f random_unit(std::mt19937& rng) {
  std::normal_distribution<float> n(0.0f, 1.0f);
  Eigen::Vector3f v;
  do v = Eigen::Vector3f(n(rng), n(rng), n(rng));
  while (v.norm() < 1e-3f);
  return v.normalized();
}

og::Ray ray_from_to(const Eigen::Vector3f& from, const Eigen::Vector3f& to) {
  return og::Ray{from, (to - from).normalized()};
}

Eigen::Matrix4f rigid(const Eigen::Vector3f& axis, float angle_deg, const Eigen::Vector3f& translation) {
  Eigen::Matrix4f T = Eigen::Matrix4f::Identity();
  T.topLeftCorner<3, 3>() = Eigen::AngleAxisf(angle_deg * 3.14159265f / 180.0f, axis.normalized()).toRotationMatrix();
  T.topRightCorner<3, 1>() = translation;
  return T;
}

const og::Ray kAlongY{Eigen::Vector3f(0, -200, 0), Eigen::Vector3f(0, 1, 0)};

}  // namespace

TEST(Picking, SphereHitsLieOnTheAnalyticSphereWithinTheTessellationBound) {
  const float R = 50.0f;
  const Eigen::Vector3f c(12.0f, -7.0f, 30.0f);
  const og::Mesh sphere = ico_sphere(R, c, 5);  // 20480 triangles
  const double rho = max_circumradius(sphere);
  const double inner = std::sqrt(double(R) * R - rho * rho);
  ASSERT_LT(R - inner, 0.05) << "the tessellation is fine enough for a 0.05 mm check";
  const double eps = 1e-4;  // float rounding of the vertices and the hit point

  og::Picker picker;
  const int id = picker.add_mesh(sphere);
  std::mt19937 rng(42);
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3f from = c + (3.0f * R + 100.0f * u01(rng)) * random_unit(rng);
    const Eigen::Vector3f to = c + 0.8f * R * u01(rng) * random_unit(rng);
    const og::Ray ray = ray_from_to(from, to);
    const auto hit = picker.pick(ray);
    ASSERT_TRUE(hit) << "ray " << i << " aims inside the sphere";
    EXPECT_EQ(hit->object, id);
    const Eigen::Vector3d o = ray.origin_mm.cast<double>(), d = ray.direction.cast<double>(), cd = c.cast<double>();
    // The mesh lies in the shell between the inner sphere and the sphere: the hit is between the
    // ray's entries into the two.
    const double t_outer = *ray_sphere(o, d, cd, R);
    const double t_inner = *ray_sphere(o, d, cd, inner);
    EXPECT_GE(hit->distance_mm, t_outer - eps) << "ray " << i;
    EXPECT_LE(hit->distance_mm, t_inner + eps) << "ray " << i;
    const double radial = (hit->point_mm.cast<double>() - cd).norm();
    EXPECT_GE(radial, inner - eps);
    EXPECT_LE(radial, R + eps);
    EXPECT_TRUE(hit->point_mm.isApprox(ray.origin_mm + hit->distance_mm * ray.direction, 1e-6f));
    // The facet normal points outward, within the facet's angular size of the radial direction.
    EXPECT_NEAR(hit->normal.norm(), 1.0f, 1e-5f);
    EXPECT_GT(hit->normal.dot((hit->point_mm - c).normalized()), std::cos(std::asin(rho / R)) - 1e-4);
    EXPECT_LT(hit->triangle, sphere.triangle_count());
  }
}

TEST(Picking, HitsMatchBruteForceMollerTrumboreOverAllTriangles) {
  const float R = 50.0f;
  const Eigen::Vector3f c(-20.0f, 40.0f, 5.0f);
  const og::Mesh sphere = ico_sphere(R, c, 4);  // 5120 triangles
  og::Picker picker;
  picker.add_mesh(sphere);
  std::mt19937 rng(1234);
  std::uniform_real_distribution<float> u11(-1.0f, 1.0f), u01(0.0f, 1.0f);
  int hits = 0, misses = 0;
  for (int i = 0; i < 400; ++i) {
    const Eigen::Vector3f from = c + (2.5f * R + 50.0f * u01(rng)) * random_unit(rng);
    const Eigen::Vector3f to = c + 1.4f * R * Eigen::Vector3f(u11(rng), u11(rng), u11(rng));  // some miss
    const og::Ray ray = ray_from_to(from, to);
    const auto hit = picker.pick(ray);
    const auto ref = brute_force(sphere, ray.origin_mm.cast<double>(), ray.direction.cast<double>());
    if (!hit || !ref) {
      // Only a ray through a silhouette edge may be judged differently.
      if (ref) {
        EXPECT_LT(ref->edge, 1e-4) << "ray " << i << " missed a triangle it crosses inside";
      }
      if (hit) ADD_FAILURE() << "ray " << i << " hit where no triangle is (t = " << hit->distance_mm << ")";
      ++misses;
      continue;
    }
    ++hits;
    EXPECT_NEAR(hit->distance_mm, ref->t, 1e-4) << "ray " << i;
    if (ref->edge > 1e-3) {  // clearly inside one triangle: the same triangle and coordinates
      EXPECT_EQ(hit->triangle, ref->triangle) << "ray " << i;
      EXPECT_NEAR(hit->barycentric.x(), ref->u, 1e-4) << "ray " << i;
      EXPECT_NEAR(hit->barycentric.y(), ref->v, 1e-4) << "ray " << i;
    }
    // The normal is the triangle's own counter-clockwise (outward) normal.
    const auto& f = sphere.triangles[hit->triangle];
    const Eigen::Vector3f a = sphere.positions_mm[f[0]], b = sphere.positions_mm[f[1]], d = sphere.positions_mm[f[2]];
    EXPECT_GT(hit->normal.dot((b - a).cross(d - a).normalized()), 1.0f - 1e-5f) << "ray " << i;
  }
  EXPECT_GT(hits, 100);
  EXPECT_GT(misses, 20);
}

TEST(Picking, RotatedAndTranslatedInstanceIsHitWhereTheTransformedSphereIsWithWorldNormals) {
  const float R = 30.0f;
  const Eigen::Vector3f c_obj(10.0f, 0.0f, 0.0f);  // off the origin so the rotation moves it
  const og::Mesh sphere = ico_sphere(R, c_obj, 4);
  const double rho = max_circumradius(sphere);
  const double inner = std::sqrt(double(R) * R - rho * rho);
  const Eigen::Matrix4f T = rigid(Eigen::Vector3f(1, 2, 3), 70.0f, Eigen::Vector3f(100.0f, -50.0f, 20.0f));
  const Eigen::Vector3f c = (T * c_obj.homogeneous()).head<3>();

  og::Picker picker;
  const int id = picker.add_mesh(sphere);
  // The untransformed position first, then move it: only the instance changes.
  ASSERT_TRUE(picker.pick(ray_from_to(c_obj + Eigen::Vector3f(0, -200, 0), c_obj)));
  picker.set_transform(id, T);
  EXPECT_FALSE(picker.pick(ray_from_to(c_obj + Eigen::Vector3f(0, -200, 0), c_obj))) << "it has moved away";

  std::mt19937 rng(99);
  std::uniform_real_distribution<float> u01(0.0f, 1.0f);
  const double eps = 5e-4;  // Embree maps the ray into the object frame in float
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3f from = c + (3.0f * R + 60.0f * u01(rng)) * random_unit(rng);
    const Eigen::Vector3f to = c + 0.8f * R * u01(rng) * random_unit(rng);
    const og::Ray ray = ray_from_to(from, to);
    const auto hit = picker.pick(ray);
    ASSERT_TRUE(hit) << "ray " << i;
    EXPECT_EQ(hit->object, id);
    const Eigen::Vector3d o = ray.origin_mm.cast<double>(), d = ray.direction.cast<double>(), cd = c.cast<double>();
    EXPECT_GE(hit->distance_mm, *ray_sphere(o, d, cd, R) - eps);
    EXPECT_LE(hit->distance_mm, *ray_sphere(o, d, cd, inner) + eps);
    // World-space outward normal (an object-frame normal would be off by up to 70 degrees).
    const Eigen::Vector3f radial = (hit->point_mm - c).normalized();
    EXPECT_NEAR(hit->normal.norm(), 1.0f, 1e-5f);
    EXPECT_GT(hit->normal.dot(radial), std::cos(std::asin(rho / R)) - 1e-4) << "ray " << i;
    if (i % 10 == 0) {  // exact triangle check against the transformed mesh
      const auto ref = brute_force(sphere, o, d, T.cast<double>());
      ASSERT_TRUE(ref);
      EXPECT_NEAR(hit->distance_mm, ref->t, 1e-3) << "ray " << i;
      if (ref->edge > 1e-3) {
        EXPECT_EQ(hit->triangle, ref->triangle) << "ray " << i;
      }
    }
  }
}

TEST(Picking, InvisibleObjectIsNotHitAndTheObjectBehindItIs) {
  og::Picker picker;
  const int front = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 3));
  const int back = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 100, 0), 3));
  auto hit = picker.pick(kAlongY);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, front);
  EXPECT_NEAR(hit->point_mm.y(), -20.0f, 0.1f);
  picker.set_visible(front, false);
  hit = picker.pick(kAlongY);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, back);
  EXPECT_NEAR(hit->point_mm.y(), 80.0f, 0.1f);
  EXPECT_NEAR(hit->distance_mm, 280.0f, 0.1f);
  picker.set_visible(back, false);
  EXPECT_FALSE(picker.pick(kAlongY));
  picker.set_visible(front, true);
  picker.set_visible(back, true);
  hit = picker.pick(kAlongY);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, front);
}

TEST(Picking, NearestOfTwoOverlappingObjectsWins) {
  og::Picker picker;
  // Added far-side first, so the answer cannot come from insertion order.
  const int b = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 15, 0), 4));
  const int a = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 4));
  auto hit = picker.pick(kAlongY);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, a);
  EXPECT_NEAR(hit->point_mm.y(), -20.0f, 0.05f);
  hit = picker.pick(og::Ray{Eigen::Vector3f(0, 200, 0), Eigen::Vector3f(0, -1, 0)});
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, b);
  EXPECT_NEAR(hit->point_mm.y(), 35.0f, 0.05f);
  EXPECT_GT(hit->normal.y(), 0.99f);  // outward, towards +y
}

TEST(Picking, MaxDistanceLimitsTheSearch) {
  og::Picker picker;
  picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 3));
  EXPECT_FALSE(picker.pick(kAlongY, 150.0f));
  EXPECT_TRUE(picker.pick(kAlongY, 190.0f));
  // The ray starts inside the sphere: the far side is hit, with the outward normal (not flipped).
  const auto inside = picker.pick(og::Ray{Eigen::Vector3f(0, 0, 0), Eigen::Vector3f(0, 1, 0)});
  ASSERT_TRUE(inside);
  EXPECT_NEAR(inside->distance_mm, 20.0f, 0.1f);
  EXPECT_GT(inside->normal.y(), 0.99f);
}

TEST(Picking, UnnormalisedDirectionsGiveDistancesInMillimetres) {
  og::Picker picker;
  picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 3));
  const auto hit = picker.pick(og::Ray{kAlongY.origin_mm, 5.0f * kAlongY.direction}, 190.0f);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->distance_mm, 180.0f, 0.1f);
  EXPECT_NEAR(hit->point_mm.y(), -20.0f, 0.1f);
}

TEST(Picking, RemovedObjectIsGoneAndItsIdIsInvalid) {
  og::Picker picker;
  const int front = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 3));
  const int back = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 100, 0), 3));
  picker.remove(front);
  auto hit = picker.pick(kAlongY);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, back);
  EXPECT_THROW(picker.remove(front), og::ArgumentError);
  EXPECT_THROW(picker.set_visible(front, true), og::ArgumentError);
  // Ids are not reused.
  const int again = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 3));
  EXPECT_NE(again, front);
  hit = picker.pick(kAlongY);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, again);
}

TEST(Picking, UpdateMeshReplacesTheGeometryAndKeepsTransformAndVisibility) {
  og::Picker picker;
  const int id = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 3));
  picker.set_transform(id, rigid(Eigen::Vector3f(0, 0, 1), 0.0f, Eigen::Vector3f(0, 0, 50)));
  ASSERT_FALSE(picker.pick(kAlongY));
  const og::Mesh small = ico_sphere(5.0f, Eigen::Vector3f(0, 0, -50), 2);  // lands on the ray after the move
  picker.update_mesh(id, small);
  auto hit = picker.pick(kAlongY);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, id);
  EXPECT_LT(hit->triangle, small.triangle_count());
  EXPECT_NEAR(hit->point_mm.y(), -5.0f, 0.2f);
  picker.set_visible(id, false);
  picker.update_mesh(id, ico_sphere(6.0f, Eigen::Vector3f(0, 0, -50), 2));
  EXPECT_FALSE(picker.pick(kAlongY)) << "still hidden after the update";
  picker.set_visible(id, true);
  hit = picker.pick(kAlongY);
  ASSERT_TRUE(hit);
  EXPECT_NEAR(hit->point_mm.y(), -6.0f, 0.2f);
}

TEST(Picking, EmptyMeshesAreAllowedAndHitNothing) {
  og::Picker picker;
  EXPECT_FALSE(picker.pick(kAlongY)) << "an empty picker";
  const int empty = picker.add_mesh(og::Mesh{});
  picker.set_transform(empty, rigid(Eigen::Vector3f(1, 0, 0), 30.0f, Eigen::Vector3f(1, 2, 3)));
  picker.set_visible(empty, true);
  EXPECT_FALSE(picker.pick(kAlongY));
  const int sphere = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 3));
  auto hit = picker.pick(kAlongY);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, sphere);
  picker.update_mesh(sphere, og::Mesh{});
  EXPECT_FALSE(picker.pick(kAlongY));
  picker.update_mesh(empty, ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 3));
  picker.set_transform(empty, Eigen::Matrix4f::Identity());
  hit = picker.pick(kAlongY);
  ASSERT_TRUE(hit);
  EXPECT_EQ(hit->object, empty);
}

TEST(Picking, BadIdsMeshesAndRaysThrowArgumentErrorNamingTheProblem) {
  og::Picker picker;
  const int id = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 2));
  for (int bad : {-1, id + 1, 1000}) {
    try {
      picker.set_visible(bad, false);
      ADD_FAILURE() << "id " << bad << " accepted";
    } catch (const og::ArgumentError& e) {
      EXPECT_NE(std::string(e.what()).find("id " + std::to_string(bad)), std::string::npos) << e.what();
    }
    EXPECT_THROW(picker.set_transform(bad, Eigen::Matrix4f::Identity()), og::ArgumentError);
    EXPECT_THROW(picker.update_mesh(bad, og::Mesh{}), og::ArgumentError);
    EXPECT_THROW(picker.remove(bad), og::ArgumentError);
  }
  og::Mesh broken = ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 1);
  broken.triangles.push_back({0, 1, uint32_t(broken.positions_mm.size())});
  EXPECT_THROW(picker.add_mesh(broken), og::ArgumentError);
  EXPECT_THROW(picker.update_mesh(id, broken), og::ArgumentError);
  EXPECT_THROW(picker.set_transform(id, Eigen::Matrix4f::Zero()), og::ArgumentError);
  EXPECT_THROW(picker.pick(og::Ray{Eigen::Vector3f(0, -100, 0), Eigen::Vector3f::Zero()}), og::ArgumentError);
  EXPECT_THROW(picker.pick(kAlongY, -1.0f), og::ArgumentError);
  // The picker still works after the errors.
  EXPECT_TRUE(picker.pick(kAlongY));
}

TEST(Picking, PickManyMatchesPickOnOneAndSeveralThreads) {
  og::Picker picker;
  const int a = picker.add_mesh(ico_sphere(30.0f, Eigen::Vector3f(0, 0, 0), 4));
  const int b = picker.add_mesh(ico_sphere(20.0f, Eigen::Vector3f(0, 0, 0), 3));
  picker.set_transform(b, rigid(Eigen::Vector3f(0, 1, 1), 45.0f, Eigen::Vector3f(40, 0, 0)));
  picker.set_visible(a, true);
  std::mt19937 rng(5);
  std::vector<og::Ray> rays;
  for (int i = 0; i < 5000; ++i)
    rays.push_back(ray_from_to(150.0f * random_unit(rng), 40.0f * random_unit(rng)));
  std::vector<std::optional<og::PickHit>> one;
  for (const og::Ray& r : rays) one.push_back(picker.pick(r));
  for (int threads : {1, 2, 0}) {
    const auto many = picker.pick_many(rays, threads);
    ASSERT_EQ(many.size(), rays.size());
    int n_hits = 0;
    for (size_t i = 0; i < rays.size(); ++i) {
      ASSERT_EQ(bool(many[i]), bool(one[i])) << "ray " << i << " threads " << threads;
      if (!many[i]) continue;
      ++n_hits;
      EXPECT_EQ(many[i]->object, one[i]->object);
      EXPECT_EQ(many[i]->triangle, one[i]->triangle);
      EXPECT_EQ(many[i]->distance_mm, one[i]->distance_mm);
    }
    EXPECT_GT(n_hits, 1000);
  }
  EXPECT_TRUE(picker.pick_many({}, 2).empty());
}
