// Exact predicates on grid points and the closed triangle-triangle test (Guigue-Devillers for two
// proper triangles in general position; edge-by-edge tests for the coplanar and degenerate cases),
// and the construction of where two triangles meet.
#include <algorithm>
#include <cmath>

#include "collision_internal.h"

namespace og::col {
namespace {

__extension__ typedef __int128 i128;

/// A grid difference (mm, exact) as integer grid units (exact: |d| < 2^38 units).
inline int64_t units(double d_mm) { return int64_t(d_mm * kUnitsPerMm); }
inline int sign(i128 v) { return (v > 0) - (v < 0); }

struct P2 {
  double x, y;
};
/// p with axis k dropped (the two others in cyclic order).
inline P2 drop(const P3& p, int k) {
  return k == 0 ? P2{p.y, p.z} : (k == 1 ? P2{p.z, p.x} : P2{p.x, p.y});
}
inline int orient2(const P2& a, const P2& b, const P2& c) { return orient2d(a.x, a.y, b.x, b.y, c.x, c.y); }

/// Exact normal (q - p) x (r - p) in grid units^2 (each component < 2^77).
std::array<i128, 3> exact_normal(const P3& p, const P3& q, const P3& r) {
  const int64_t ax = units(q.x - p.x), ay = units(q.y - p.y), az = units(q.z - p.z);
  const int64_t bx = units(r.x - p.x), by = units(r.y - p.y), bz = units(r.z - p.z);
  return {i128(ay) * bz - i128(az) * by, i128(az) * bx - i128(ax) * bz, i128(ax) * by - i128(ay) * bx};
}

/// The axis along which the triangle's exact normal is largest (its projection along it keeps the
/// triangle's shape up to an affine map); only for non-degenerate triangles.
int dominant_axis(const P3& p, const P3& q, const P3& r) {
  const auto n = exact_normal(p, q, r);
  const i128 a0 = n[0] < 0 ? -n[0] : n[0], a1 = n[1] < 0 ? -n[1] : n[1], a2 = n[2] < 0 ? -n[2] : n[2];
  if (a0 >= a1 && a0 >= a2) return 0;
  return a1 >= a2 ? 1 : 2;
}

bool collinear(const P3* const t[3]) {
  const auto n = exact_normal(*t[0], *t[1], *t[2]);
  return n[0] == 0 && n[1] == 0 && n[2] == 0;
}

/// b lies in the closed box of segment a c (b collinear with them).
inline bool in_box(const P2& a, const P2& b, const P2& c) {
  return std::min(a.x, c.x) <= b.x && b.x <= std::max(a.x, c.x) && std::min(a.y, c.y) <= b.y &&
         b.y <= std::max(a.y, c.y);
}

/// Closed 2D segments p1 p2 and p3 p4 (either may be a point) share a point.
bool seg_seg_2d(const P2& p1, const P2& p2, const P2& p3, const P2& p4) {
  const int d1 = orient2(p3, p4, p1), d2 = orient2(p3, p4, p2);
  const int d3 = orient2(p1, p2, p3), d4 = orient2(p1, p2, p4);
  if (d1 * d2 < 0 && d3 * d4 < 0) return true;
  if (d1 == 0 && in_box(p3, p1, p4)) return true;
  if (d2 == 0 && in_box(p3, p2, p4)) return true;
  if (d3 == 0 && in_box(p1, p3, p2)) return true;
  if (d4 == 0 && in_box(p1, p4, p2)) return true;
  return false;
}

/// p in the closed non-degenerate triangle a b c.
bool point_in_tri_2d(const P2& p, const P2& a, const P2& b, const P2& c) {
  const int o0 = orient2(a, b, p), o1 = orient2(b, c, p), o2 = orient2(c, a, p);
  const bool pos = o0 > 0 || o1 > 0 || o2 > 0, neg = o0 < 0 || o1 < 0 || o2 < 0;
  return !(pos && neg);
}

bool seg_tri_2d(const P2& a, const P2& b, const P2 t[3]) {
  if (point_in_tri_2d(a, t[0], t[1], t[2]) || point_in_tri_2d(b, t[0], t[1], t[2])) return true;
  for (int i = 0; i < 3; ++i)
    if (seg_seg_2d(a, b, t[i], t[(i + 1) % 3])) return true;
  return false;
}

/// Closed segment a b against the closed non-degenerate triangle t; sa, sb: the exact sides of a, b
/// relative to t's plane.
bool seg_tri(const P3& a, const P3& b, int sa, int sb, const P3* const t[3]) {
  if (sa == sb && sa != 0) return false;
  if (sa == 0 && sb == 0) {  // in t's plane
    const int k = dominant_axis(*t[0], *t[1], *t[2]);
    const P2 t2[3] = {drop(*t[0], k), drop(*t[1], k), drop(*t[2], k)};
    return seg_tri_2d(drop(a, k), drop(b, k), t2);
  }
  // The line a b crosses t's plane in one point, which lies on the segment: it is in the closed
  // triangle iff the line passes no edge on the wrong side (Plücker signs not of both kinds).
  const int o0 = orient3d(a, b, *t[0], *t[1]), o1 = orient3d(a, b, *t[1], *t[2]), o2 = orient3d(a, b, *t[2], *t[0]);
  const bool pos = o0 > 0 || o1 > 0 || o2 > 0, neg = o0 < 0 || o1 < 0 || o2 < 0;
  return !(pos && neg);
}

/// Closed 3D segments (either may be a point).
bool seg_seg_3d(const P3& a, const P3& b, const P3& c, const P3& d) {
  if (orient3d(a, b, c, d) != 0) return false;
  // Coplanar: a projection along an axis that the common plane (or line) is not parallel to is
  // one-to-one on it, and every projection of intersecting segments intersects; so they meet iff
  // all three projections do.
  for (int k = 0; k < 3; ++k)
    if (!seg_seg_2d(drop(a, k), drop(b, k), drop(c, k), drop(d, k))) return false;
  return true;
}

/// Guigue-Devillers: which vertex of a triangle is alone on its side of the other's plane, from the
/// signs d of its vertices (not all equal and non-zero, not all zero). `pos`: alone on the positive
/// side (or the others on the negative side).
inline void isolate(const int d[3], int& i, bool& pos) {
  if (d[0] > 0) {
    if (d[1] > 0) i = 2, pos = false;
    else if (d[2] > 0) i = 1, pos = false;
    else i = 0, pos = true;
  } else if (d[0] < 0) {
    if (d[1] < 0) i = 2, pos = true;
    else if (d[2] < 0) i = 1, pos = true;
    else i = 0, pos = false;
  } else if (d[1] > 0) {
    if (d[2] > 0) i = 0, pos = false;
    else i = 1, pos = true;
  } else if (d[1] < 0) {
    if (d[2] < 0) i = 0, pos = true;
    else i = 1, pos = false;
  } else {
    i = 2, pos = d[2] > 0;
  }
}

/// The two edges (s_min -> t_min, s_max -> t_max) of a triangle that bound its interval on the
/// planes' common line, as vertex indices.
inline void interval_edges(const int d[3], int e[4]) {
  int i;
  bool pos;
  isolate(d, i, pos);
  const int j = (i + 1) % 3, k = (i + 2) % 3;
  if (pos) e[0] = i, e[1] = j, e[2] = k, e[3] = i;
  else e[0] = k, e[1] = i, e[2] = i, e[3] = j;
}

inline bool all_same_strict(const int s[3]) { return (s[0] > 0 && s[1] > 0 && s[2] > 0) || (s[0] < 0 && s[1] < 0 && s[2] < 0); }

/// The decision once the signs are known (st: t's vertices against u's plane; su the converse).
bool decide(const P3* const t[3], const P3* const u[3], const int st[3], const int su[3]) {
  const bool nz_t = st[0] != 0 || st[1] != 0 || st[2] != 0;  // then u is not degenerate
  const bool nz_u = su[0] != 0 || su[1] != 0 || su[2] != 0;  // then t is not degenerate
  if (nz_t && nz_u) {
    int e1[4], e2[4];
    interval_edges(st, e1);
    interval_edges(su, e2);
    return orient3d(*t[e1[0]], *t[e1[1]], *u[e2[0]], *u[e2[1]]) <= 0 &&
           orient3d(*t[e1[2]], *t[e1[3]], *u[e2[3]], *u[e2[2]]) <= 0;
  }
  // t all in u's plane while some u vertex is off t's plane: u must be degenerate (a proper u
  // containing t in its plane would be coplanar with t), and t is proper. Symmetric below.
  if (!nz_t && nz_u) {
    for (int i = 0; i < 3; ++i)
      if (seg_tri(*u[i], *u[(i + 1) % 3], su[i], su[(i + 1) % 3], t)) return true;
    return false;
  }
  if (nz_t && !nz_u) {
    for (int i = 0; i < 3; ++i)
      if (seg_tri(*t[i], *t[(i + 1) % 3], st[i], st[(i + 1) % 3], u)) return true;
    return false;
  }
  const bool deg_t = collinear(t), deg_u = collinear(u);
  if (!deg_t && !deg_u) {  // coplanar proper triangles
    const int k = dominant_axis(*t[0], *t[1], *t[2]);
    const P2 a[3] = {drop(*t[0], k), drop(*t[1], k), drop(*t[2], k)};
    const P2 b[3] = {drop(*u[0], k), drop(*u[1], k), drop(*u[2], k)};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (seg_seg_2d(a[i], a[(i + 1) % 3], b[j], b[(j + 1) % 3])) return true;
    return point_in_tri_2d(a[0], b[0], b[1], b[2]) || point_in_tri_2d(b[0], a[0], a[1], a[2]);
  }
  if (deg_t && !deg_u) {  // a degenerate triangle is the union of its edges
    for (int i = 0; i < 3; ++i)
      if (seg_tri(*t[i], *t[(i + 1) % 3], 0, 0, u)) return true;
    return false;
  }
  if (!deg_t && deg_u) {
    for (int i = 0; i < 3; ++i)
      if (seg_tri(*u[i], *u[(i + 1) % 3], 0, 0, t)) return true;
    return false;
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (seg_seg_3d(*t[i], *t[(i + 1) % 3], *u[j], *u[(j + 1) % 3])) return true;
  return false;
}

// ---- constructions (double precision) ----

inline P3 lerp(const P3& a, const P3& b, double s) {
  return {a.x + (b.x - a.x) * s, a.y + (b.y - a.y) * s, a.z + (b.z - a.z) * s};
}
inline P3 sub(const P3& a, const P3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline P3 cross(const P3& a, const P3& b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline double dot(const P3& a, const P3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline double norm2(const P3& a) { return dot(a, a); }
inline bool lex_less(const P3& a, const P3& b) {
  return a.x != b.x ? a.x < b.x : (a.y != b.y ? a.y < b.y : a.z < b.z);
}

/// Where edge s t meets the plane whose signed determinants at s and t are ds, dt (exact signs ss,
/// st, not both zero, not equal and non-zero). Evaluated with the edge's endpoints in a canonical
/// order, so the two triangles sharing the edge compute the same bits.
P3 edge_plane_point(const P3& s, const P3& t, int ss, int st, double ds, double dt) {
  if (ss == 0) return s;
  if (st == 0) return t;
  const bool swap = lex_less(t, s);
  const P3& a = swap ? t : s;
  const P3& b = swap ? s : t;
  const double da = swap ? dt : ds, db = swap ? ds : dt;
  double f = da / (da - db);
  if (!(f >= 0)) f = 0;  // NaN or a filtered value of the wrong sign
  if (f > 1) f = 1;
  return lerp(a, b, f);
}

/// Clips a convex polygon lying (nearly) in the plane of proper triangle u (normal n) to u.
std::vector<P3> clip_to_triangle(std::vector<P3> poly, const P3* const u[3], const P3& n) {
  std::vector<P3> next;
  for (int i = 0; i < 3 && !poly.empty(); ++i) {
    const P3& o = *u[i];
    const P3 w = cross(n, sub(*u[(i + 1) % 3], o));  // points into u
    const double tol = 1e-12 * std::sqrt(norm2(w));
    next.clear();
    const size_t m = poly.size();
    for (size_t k = 0; k < m; ++k) {
      const P3& p = poly[k];
      const P3& q = poly[(k + 1) % m];
      const double fp = dot(w, sub(p, o)), fq = dot(w, sub(q, o));
      const bool ip = fp >= -tol, iq = fq >= -tol;
      if (ip) next.push_back(p);
      if (ip != iq && m > 1) {
        double f = fp / (fp - fq);
        f = std::clamp(std::isfinite(f) ? f : 0.5, 0.0, 1.0);
        next.push_back(lerp(p, q, f));
      }
    }
    poly.swap(next);
  }
  // Drop repeated points.
  std::vector<P3> out;
  for (const P3& p : poly)
    if (out.empty() || norm2(sub(p, out.back())) > 1e-24) out.push_back(p);
  while (out.size() > 1 && norm2(sub(out.front(), out.back())) <= 1e-24) out.pop_back();
  return out;
}

/// The two points of a collinear set farthest apart along its dominant direction.
std::array<P3, 2> extremes(const std::vector<P3>& pts) {
  P3 lo = pts[0], hi = pts[0];
  double best = -1;
  for (const P3& p : pts)
    for (const P3& q : pts)
      if (const double d = norm2(sub(p, q)); d > best) best = d, lo = p, hi = q;
  return {lo, hi};
}

/// A degenerate triangle as the segment between its two vertices farthest apart.
std::array<P3, 2> as_segment(const P3* const t[3]) { return extremes({*t[0], *t[1], *t[2]}); }

/// Midpoint of the closest points of segments p1 q1, p2 q2 (Ericson 5.1.9; degenerate ones too).
P3 segment_segment_mid(const P3& p1, const P3& q1, const P3& p2, const P3& q2) {
  const P3 d1 = sub(q1, p1), d2 = sub(q2, p2), r = sub(p1, p2);
  const double a = norm2(d1), e = norm2(d2), f = dot(d2, r);
  double s = 0, t = 0;
  if (a <= 0 && e <= 0) {
  } else if (a <= 0) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = dot(d1, r);
    if (e <= 0) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = dot(d1, d2), den = a * e - b * b;
      s = den > 0 ? std::clamp((b * f - c * e) / den, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) t = 0, s = std::clamp(-c / a, 0.0, 1.0);
      else if (t > 1) t = 1, s = std::clamp((b - c) / a, 0.0, 1.0);
    }
  }
  return lerp(lerp(p1, q1, s), lerp(p2, q2, t), 0.5);
}

/// Fallback for a construction that lost the (exactly known) contact to rounding: the midpoint of
/// the closest pair among vertex-triangle and edge-edge distances.
P3 nearest_contact(const P3* const t[3], const P3* const u[3]) {
  P3 best{};
  double best_d = INFINITY;
  auto consider = [&](const P3& p, const P3& q) {
    const double d = norm2(sub(p, q));
    if (d < best_d) best_d = d, best = lerp(p, q, 0.5);
  };
  for (int i = 0; i < 3; ++i) {
    consider(*t[i], closest_point_on_triangle(*t[i], *u[0], *u[1], *u[2]));
    consider(*u[i], closest_point_on_triangle(*u[i], *t[0], *t[1], *t[2]));
  }
  return best;
}

}  // namespace

int orient3d_exact(const P3& p, const P3& q, const P3& r, const P3& s) {
  const int64_t ax = units(q.x - p.x), ay = units(q.y - p.y), az = units(q.z - p.z);
  const int64_t bx = units(r.x - p.x), by = units(r.y - p.y), bz = units(r.z - p.z);
  const int64_t cx = units(s.x - p.x), cy = units(s.y - p.y), cz = units(s.z - p.z);
  const i128 m0 = i128(ay) * bz - i128(az) * by;  // |.| < 2^77
  const i128 m1 = i128(az) * bx - i128(ax) * bz;
  const i128 m2 = i128(ax) * by - i128(ay) * bx;
  return sign(m0 * cx + m1 * cy + m2 * cz);  // each product < 2^115, the sum < 2^117
}

int orient2d_exact(double ax, double ay, double bx, double by, double cx, double cy) {
  const i128 l = i128(units(ax - cx)) * units(by - cy), r = i128(units(ay - cy)) * units(bx - cx);
  return sign(l - r);
}

bool tri_tri_intersect(const P3* const t[3], const P3* const u[3], const TriPlane& tp, const TriPlane& up) {
  int su[3], st[3];
  double det;
  for (int k = 0; k < 3; ++k) su[k] = tp.side(*u[k], det);
  if (all_same_strict(su)) return false;
  for (int k = 0; k < 3; ++k) st[k] = up.side(*t[k], det);
  if (all_same_strict(st)) return false;
  return decide(t, u, st, su);
}

bool tri_tri_intersect(const P3* const t[3], const P3* const u[3]) {
  TriPlane tp, up;
  tp.set(*t[0], *t[1], *t[2]);
  up.set(*u[0], *u[1], *u[2]);
  return tri_tri_intersect(t, u, tp, up);
}

bool tri_tri_construct(const P3* const t[3], const P3* const u[3], std::vector<std::array<P3, 2>>& out) {
  TriPlane tp, up;
  tp.set(*t[0], *t[1], *t[2]);
  up.set(*u[0], *u[1], *u[2]);
  int st[3], su[3];
  double dt[3], du[3];
  for (int k = 0; k < 3; ++k) st[k] = up.side(*t[k], dt[k]), su[k] = tp.side(*u[k], du[k]);
  const bool nz_t = st[0] != 0 || st[1] != 0 || st[2] != 0;
  const bool nz_u = su[0] != 0 || su[1] != 0 || su[2] != 0;
  if (nz_t && nz_u) {
    // Each triangle meets the common line of the planes in an interval; the answer is their
    // overlap (not empty: the exact test said so; rounding may make it look empty by a hair).
    int e1[4], e2[4];
    interval_edges(st, e1);
    interval_edges(su, e2);
    P3 i1[2] = {edge_plane_point(*t[e1[0]], *t[e1[1]], st[e1[0]], st[e1[1]], dt[e1[0]], dt[e1[1]]),
                edge_plane_point(*t[e1[2]], *t[e1[3]], st[e1[2]], st[e1[3]], dt[e1[2]], dt[e1[3]])};
    P3 i2[2] = {edge_plane_point(*u[e2[0]], *u[e2[1]], su[e2[0]], su[e2[1]], du[e2[0]], du[e2[1]]),
                edge_plane_point(*u[e2[2]], *u[e2[3]], su[e2[2]], su[e2[3]], du[e2[2]], du[e2[3]])};
    // Order along the common line by the coordinate it changes most, taken from the two candidate
    // points farthest apart (robust also when the planes are nearly parallel).
    const P3 c4[4] = {i1[0], i1[1], i2[0], i2[1]};
    P3 dir{0, 0, 0};
    double far = -1;
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j)
        if (const double d = norm2(sub(c4[i], c4[j])); d > far) far = d, dir = sub(c4[i], c4[j]);
    const int k = std::fabs(dir.x) >= std::fabs(dir.y) && std::fabs(dir.x) >= std::fabs(dir.z)
                      ? 0
                      : (std::fabs(dir.y) >= std::fabs(dir.z) ? 1 : 2);
    if (i1[1][k] < i1[0][k]) std::swap(i1[0], i1[1]);
    if (i2[1][k] < i2[0][k]) std::swap(i2[0], i2[1]);
    P3 lo = i1[0][k] >= i2[0][k] ? i1[0] : i2[0];
    P3 hi = i1[1][k] <= i2[1][k] ? i1[1] : i2[1];
    if (hi[k] < lo[k]) lo = hi = lerp(lo, hi, 0.5);
    out.push_back({lo, hi});
    return false;
  }
  const bool deg_t = collinear(t), deg_u = collinear(u);
  const size_t before = out.size();
  auto emit_polygon = [&](const std::vector<P3>& poly, bool segment_only) {
    if (poly.empty()) return;
    if (poly.size() == 1) {
      out.push_back({poly[0], poly[0]});
    } else if (poly.size() == 2 || segment_only) {
      out.push_back(extremes(poly));
    } else {
      for (size_t i = 0; i < poly.size(); ++i) out.push_back({poly[i], poly[(i + 1) % poly.size()]});
    }
  };
  const bool coplanar = !deg_t && !deg_u;  // nz_t or nz_u would have been set otherwise
  if (coplanar) {
    emit_polygon(clip_to_triangle({*t[0], *t[1], *t[2]}, u, P3{up.nx, up.ny, up.nz}), false);
  } else if (deg_t != deg_u) {
    const P3* const* d = deg_t ? t : u;  // the degenerate one, as a segment
    const P3* const* f = deg_t ? u : t;  // the proper one
    const TriPlane& fp = deg_t ? up : tp;
    const auto seg = as_segment(d);
    double d0, d1;
    const int s0 = fp.side(seg[0], d0), s1 = fp.side(seg[1], d1);
    if (s0 == 0 && s1 == 0) {
      emit_polygon(clip_to_triangle({seg[0], seg[1]}, f, P3{fp.nx, fp.ny, fp.nz}), true);
    } else {
      const P3 x = edge_plane_point(seg[0], seg[1], s0, s1, d0, d1);
      out.push_back({x, x});
    }
  } else {
    const auto s = as_segment(t), v = as_segment(u);
    const P3 d1 = sub(s[1], s[0]), d2 = sub(v[1], v[0]);
    const double l1 = norm2(d1), l2 = norm2(d2);
    const P3 c = cross(d1, d2);
    if (l1 > 0 && l2 > 0 && norm2(c) <= 1e-24 * l1 * l2 &&
        norm2(cross(d1, sub(v[0], s[0]))) <= 1e-24 * l1 * std::max(l1, l2)) {  // collinear: overlap
      const int k = std::fabs(d1.x) >= std::fabs(d1.y) && std::fabs(d1.x) >= std::fabs(d1.z)
                        ? 0
                        : (std::fabs(d1.y) >= std::fabs(d1.z) ? 1 : 2);
      P3 a0 = s[0], a1 = s[1], b0 = v[0], b1 = v[1];
      if (a1[k] < a0[k]) std::swap(a0, a1);
      if (b1[k] < b0[k]) std::swap(b0, b1);
      P3 lo = a0[k] >= b0[k] ? a0 : b0, hi = a1[k] <= b1[k] ? a1 : b1;
      if (hi[k] < lo[k]) lo = hi = lerp(lo, hi, 0.5);
      out.push_back({lo, hi});
    } else {
      const P3 x = segment_segment_mid(s[0], s[1], v[0], v[1]);
      out.push_back({x, x});
    }
  }
  if (out.size() == before) {
    const P3 x = nearest_contact(t, u);
    out.push_back({x, x});
  }
  return coplanar;
}

P3 closest_point_on_triangle(const P3& p, const P3& a, const P3& b, const P3& c) {
  const P3 ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  const double d1 = dot(ab, ap), d2 = dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const P3 bp = sub(p, b);
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double den = d1 - d3;
    return den > 0 ? lerp(a, b, d1 / den) : a;
  }
  const P3 cp = sub(p, c);
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double den = d2 - d6;
    return den > 0 ? lerp(a, c, d2 / den) : a;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double den = (d4 - d3) + (d5 - d6);
    return den > 0 ? lerp(b, c, (d4 - d3) / den) : b;
  }
  const double sum = va + vb + vc;
  if (!(sum > 0)) {  // degenerate triangle: the nearest of its edges
    P3 best = a;
    double bd = norm2(sub(p, a));
    const P3* v[3] = {&a, &b, &c};
    for (int i = 0; i < 3; ++i) {
      const P3& s = *v[i];
      const P3& e = *v[(i + 1) % 3];
      const P3 d = sub(e, s);
      const double l = norm2(d);
      const double f = l > 0 ? std::clamp(dot(sub(p, s), d) / l, 0.0, 1.0) : 0.0;
      const P3 x = lerp(s, e, f);
      if (const double dd = norm2(sub(p, x)); dd < bd) bd = dd, best = x;
    }
    return best;
  }
  const double v = vb / sum, w = vc / sum;
  return {a.x + ab.x * v + ac.x * w, a.y + ab.y * v + ac.y * w, a.z + ab.z * v + ac.z * w};
}

}  // namespace og::col
