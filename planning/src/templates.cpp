#include "planning/templates.h"

#include <algorithm>
#include <Eigen/Geometry>
#include <cmath>
#include <optional>
#include <string>
#include <utility>

#include "engine/error.h"

namespace og::plan {
namespace {

using Eigen::Vector3d;

// Throws og::ArgumentError naming the missing ones among `needed`.
void require(const LandmarkSet& lm, const char* what, const std::vector<std::string>& needed) {
  std::string missing;
  for (const auto& n : needed)
    if (!lm.find(n)) missing.append(missing.empty() ? "" : ", ").append(n);
  if (missing.empty()) return;
  std::string all;
  for (const auto& n : needed) all.append(all.empty() ? "" : ", ").append(n);
  throw ArgumentError(std::string(what).append(" template needs landmarks ").append(all).append(" (missing: ").append(missing).append(")"));
}

Vector3d at(const LandmarkSet& lm, const std::string& name) { return lm.find(name)->p_ct_mm; }
const Vector3d* maybe(const LandmarkSet& lm, const std::string& name) {
  const Landmark* l = lm.find(name);
  return l ? &l->p_ct_mm : nullptr;
}

void check_positive(const char* what, const char* field, double v) {
  if (!(std::isfinite(v) && v > 0))
    throw ArgumentError(std::string(what).append(" template: ").append(field).append(" must be positive and finite, got ").append(std::to_string(v)));
}

// Rounded to 1 / per_unit: the double nearest the decimal, so its shortest text is that decimal.
double round_to(double v, double per_unit) { return std::round(v * per_unit) / per_unit + 0.0; }
Vector3d round_point(const Vector3d& p) { return {round_to(p.x(), 100), round_to(p.y(), 100), round_to(p.z(), 100)}; }
Vector3d round_dir(const Vector3d& d) { return {round_to(d.x(), 1e5), round_to(d.y(), 1e5), round_to(d.z(), 1e5)}; }

// An orthonormal planning frame: origin o, in-plane anterior a and lateral l (towards patient
// left), normal n (superior).
struct Frame {
  Vector3d o, a, l, n;
  Vector3d to_ct(double along_a, double along_l, double along_n) const { return o + along_a * a + along_l * l + along_n * n; }
  double ca(const Vector3d& p) const { return a.dot(p - o); }
  double cl(const Vector3d& p) const { return l.dot(p - o); }
};

// A plane cut bounded by the rectangle [a0, a1] x [l0, l1] at height h of the frame (normal n).
OpCutPlane rect_plane(const std::string& name, const Frame& f, double a0, double a1, double l0, double l1, double h,
                      double kerf) {
  OpCutPlane c;
  c.name = name;
  c.normal = round_dir(f.n);
  c.point_mm = round_point(f.to_ct(0.5 * (a0 + a1), 0.5 * (l0 + l1), h));
  for (const auto& [ca, cl] : {std::pair{a1, l0}, std::pair{a1, l1}, std::pair{a0, l1}, std::pair{a0, l0}})
    c.polygon_mm.push_back(round_point(f.to_ct(ca, cl, h)));
  c.kerf_mm = kerf;
  return c;
}

// The plane through p0, p1, p2 with its normal pointing superior (+z); throws when degenerate.
Vector3d plane_normal(const char* what, const Vector3d& p0, const Vector3d& p1, const Vector3d& p2) {
  Vector3d n = (p1 - p0).cross(p2 - p0);
  const double scale = (p1 - p0).norm() * (p2 - p0).norm();
  if (!(n.norm() > 1e-3 * scale) || !(scale > 0))
    throw ArgumentError(std::string(what).append(" template: the landmarks are collinear or coincide; no occlusal plane through them"));
  n.normalize();
  if (n.z() < 0) n = -n;
  return n;
}

}  // namespace

std::vector<Op> lefort1_template(const LandmarkSet& lm, double height, double kerf) {
  const char* what = "lefort1";
  require(lm, what, {"U1", "U6-L", "U6-R"});
  check_positive(what, "height", height);
  check_positive(what, "kerf", kerf);
  const Vector3d u1 = at(lm, "U1"), u6l = at(lm, "U6-L"), u6r = at(lm, "U6-R");
  Frame f;
  f.n = plane_normal(what, u1, u6l, u6r);
  f.o = 0.5 * (u6l + u6r);
  Vector3d fwd = (u1 - f.o) - f.n.dot(u1 - f.o) * f.n;
  if (fwd.norm() < 1e-6) throw ArgumentError("lefort1 template: U1 lies on the line of U6-L and U6-R");
  f.a = fwd.normalized();
  f.l = f.n.cross(f.a);
  if (f.l.dot(u6l - u6r) < 0) f.l = -f.l;
  const double a0 = -kLeFortPosterior_mm, a_step = -kLeFortStep_mm, a1 = f.ca(u1) + kLeFortAnterior_mm;
  const double lmin = std::min(f.cl(u6l), f.cl(u6r)), lmax = std::max(f.cl(u6l), f.cl(u6r));
  const double w0 = lmin - kLeFortLateralAnterior_mm, w1 = lmax + kLeFortLateralAnterior_mm;  // wide
  const double n0 = lmin - kLeFortLateralPosterior_mm, n1 = lmax + kLeFortLateralPosterior_mm;  // narrow
  std::vector<Op> out;
  OpCutPlane h;
  h.name = "lefort1-horizontal";
  h.normal = round_dir(f.n);
  h.point_mm = round_point(f.to_ct(0.5 * (a_step + a1), 0.5 * (w0 + w1), height));
  for (const auto& [ca, cl] : {std::pair{a1, w0}, std::pair{a1, w1}, std::pair{a_step, w1}, std::pair{a_step, n1},
                               std::pair{a0, n1}, std::pair{a0, n0}, std::pair{a_step, n0}, std::pair{a_step, w0}})
    h.polygon_mm.push_back(round_point(f.to_ct(ca, cl, height)));
  h.kerf_mm = kerf;
  out.push_back(h);
  // The pterygomaxillary plane: normal -a (posterior), spanning lateral x height.
  Frame g;
  g.o = f.o;
  g.n = -f.a;     // the plane's normal
  g.a = f.n;      // "along a" of the rectangle = height above the occlusal plane
  g.l = f.l;
  out.push_back(rect_plane("lefort1-pterygomaxillary", g, -kLeFortBelow_mm, height + 1.0, n0, n1, kLeFortPosterior_mm, kerf));
  return out;
}

std::vector<Op> mandible_separation_template(const LandmarkSet& lm, double kerf) {
  const char* what = "mandible-separation";
  require(lm, what, {"U1", "L1"});
  check_positive(what, "kerf", kerf);
  const Vector3d inc = 0.5 * (at(lm, "U1") + at(lm, "L1"));
  // Per side, the molar point between the occlusal planes (or the one molar landmark present).
  auto molar = [&](const char* u, const char* l) -> std::optional<Vector3d> {
    const Vector3d* pu = maybe(lm, u);
    const Vector3d* pl = maybe(lm, l);
    if (pu && pl) return 0.5 * (*pu + *pl);
    if (pu) return *pu;
    if (pl) return *pl;
    return std::nullopt;
  };
  const std::optional<Vector3d> ml = molar("U6-L", "L6-L"), mr = molar("U6-R", "L6-R");
  Frame f;
  const Vector3d z(0, 0, 1), x(1, 0, 0);
  double a0 = 0, a1 = 0, l0 = 0, l1 = 0;
  if (ml && mr) {
    f.n = plane_normal(what, inc, *ml, *mr);
    f.o = inc;
    const Vector3d mid = 0.5 * (*ml + *mr);
    Vector3d fwd = (inc - mid) - f.n.dot(inc - mid) * f.n;
    if (fwd.norm() < 1e-6) throw ArgumentError("mandible-separation template: the incisors lie on the line of the molars");
    f.a = fwd.normalized();
    f.l = f.n.cross(f.a);
    if (f.l.dot(*ml - *mr) < 0) f.l = -f.l;
    a0 = std::min(f.ca(*ml), f.ca(*mr)) - kSeparationPosterior_mm;
    l0 = std::min({0.0, f.cl(*ml), f.cl(*mr)}) - kSeparationLateral_mm;
    l1 = std::max({0.0, f.cl(*ml), f.cl(*mr)}) + kSeparationLateral_mm;
  } else if (ml || mr) {
    const Vector3d m = ml ? *ml : *mr;
    const Vector3d v = inc - m;
    if (v.norm() < 1e-6) throw ArgumentError("mandible-separation template: the incisor and molar landmarks coincide");
    // The plane through the incisor-molar line, as close to axial as possible.
    const Vector3d vh = v.normalized();
    Vector3d n = z - z.dot(vh) * vh;
    if (n.norm() < 1e-6) throw ArgumentError("mandible-separation template: the incisor-molar line is vertical");
    f.n = n.normalized();
    f.o = inc;
    // Anterior: the horizontal part of the incisor-molar line would turn with the arch; take the
    // in-plane direction closest to CT anterior (-y) instead, and lateral towards +x.
    const Vector3d ant(0, -1, 0);
    Vector3d fwd = ant - f.n.dot(ant) * f.n;
    if (fwd.norm() < 1e-6) throw ArgumentError("mandible-separation template: cannot orient the plane");
    f.a = fwd.normalized();
    f.l = f.n.cross(f.a);
    if (f.l.dot(x) < 0) f.l = -f.l;
    a0 = f.ca(m) - kSeparationPosterior_mm;
    const double half = std::abs(f.cl(m)) + kSeparationLateral_mm;
    l0 = -half;
    l1 = half;
  } else {
    f.n = z;
    f.o = inc;
    f.a = Vector3d(0, -1, 0);
    f.l = x;
    a0 = -kSeparationNoMolar_mm;
    l0 = -kSeparationNoMolarHalfWidth_mm;
    l1 = kSeparationNoMolarHalfWidth_mm;
  }
  a1 = kSeparationAnterior_mm;
  std::vector<Op> out;
  out.push_back(rect_plane("mandible-separation", f, a0, a1, l0, l1, 0.0, kerf));
  return out;
}

std::vector<Op> sagittal_split_template(const LandmarkSet& lm, char side, double kerf, double depth) {
  if (side != 'L' && side != 'R')
    throw ArgumentError(std::string("sagittal-split template: side must be 'L' or 'R', got '").append(1, side).append("'"));
  const std::string s(1, side);
  const std::string what = "sagittal-split-" + s;
  const std::string go_name = "Go-" + s, l6_name = "L6-" + s;
  require(lm, what.c_str(), {go_name, l6_name});
  check_positive(what.c_str(), "kerf", kerf);
  check_positive(what.c_str(), "depth", depth);
  const Vector3d go = at(lm, go_name), l6 = at(lm, l6_name);
  const double sign = side == 'L' ? 1.0 : -1.0;  // LPS: +x is patient left
  const Vector3d lat(sign, 0, 0), up(0, 0, 1);
  const double dy = l6.y() - go.y();
  if (!(std::abs(dy) > 1.0))
    throw ArgumentError(std::string(what).append(" template: ").append(l6_name).append(" is not in front of ").append(go_name));
  const Vector3d ant(0, dy > 0 ? 1.0 : -1.0, 0);
  if (ant.y() > 0)  // LPS: anterior is -y; a molar behind the gonion means a mislabelled landmark
    throw ArgumentError(std::string(what).append(" template: ").append(l6_name).append(" lies behind ").append(go_name).append(" (LPS: anterior is -y)"));
  if (const Vector3d* b = maybe(lm, "B"))
    if (lat.dot(l6 - *b) <= 0)
      throw ArgumentError(std::string(what).append(" template: ").append(l6_name).append(" is not on the ").append(side == 'L' ? "left" : "right")
                              .append(" of B (LPS: +x is patient left)"));
  double z_bottom = go.z() - 8.0;
  if (const Vector3d* me = maybe(lm, "Me")) z_bottom = std::min(z_bottom, me->z() - 3.0);
  else if (const Vector3d* b = maybe(lm, "B")) z_bottom = std::min(z_bottom, b->z() - 20.0);
  const double buccal = std::max(lat.dot(l6), lat.dot(go)) + kSagittalLateralOffset_mm;  // along lat
  auto on_buccal = [&](Vector3d p) {
    p += (buccal - lat.dot(p)) * lat;
    return round_point(p);
  };
  OpCutCurve c;
  c.name = what;
  const Vector3d p0 = l6 - 25.0 * ant + 8.0 * up;
  const Vector3d p1 = l6 - 12.0 * ant - 6.0 * up;
  Vector3d p2 = p1;
  p2.z() = std::min(z_bottom, p1.z() - 1.0);
  c.points_mm = {on_buccal(p0), on_buccal(p1), on_buccal(p2)};
  c.direction = round_dir(-lat);
  c.depth_mm = kSagittalLateralOffset_mm + depth;
  c.kerf_mm = kerf;
  return {c};
}

std::vector<Op> expand_template(const OpTemplate& t, const LandmarkSet& lm) {
  const double kerf = t.kerf_mm.value_or(1.0);
  switch (t.kind) {
    case OpTemplate::Kind::LeFort1: return lefort1_template(lm, t.height_mm.value_or(27.0), kerf);
    case OpTemplate::Kind::MandibleSeparation: return mandible_separation_template(lm, kerf);
    case OpTemplate::Kind::SagittalSplitL: return sagittal_split_template(lm, 'L', kerf, t.depth_mm.value_or(8.0));
    case OpTemplate::Kind::SagittalSplitR: return sagittal_split_template(lm, 'R', kerf, t.depth_mm.value_or(8.0));
  }
  return {};
}

}  // namespace og::plan
