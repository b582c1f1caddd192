// Virtual osteotomy on a bone label volume: the bone mask, bounded plane cuts and swept curve cuts,
// the split into connected components, and per-segment surfaces. See planning/osteotomy.h.
#include "planning/osteotomy.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <string>

#include "engine/error.h"
#include "engine/isosurface.h"
#include "engine/mesh_ops.h"
#include "engine/parallel.h"

namespace og::plan {
namespace {

template <class T>
std::string str(const T& v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

std::string vec_str(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return s.str();
}

// An inclusive voxel index box; empty when lo > hi on any axis.
struct IndexBox {
  std::array<int, 3> lo{0, 0, 0}, hi{-1, -1, -1};
  bool empty() const { return lo[0] > hi[0] || lo[1] > hi[1] || lo[2] > hi[2]; }
};

// The voxels of `labels` whose centres can lie in the region spanned by the fractional index
// bounds [mn, mx] (clipped to the grid, rounded outward by a hair so boundary voxels are tested).
IndexBox clip_box(const LabelVolume& labels, const Eigen::Vector3d& mn, const Eigen::Vector3d& mx) {
  IndexBox b;
  constexpr double kHair = 1e-6;
  for (int a = 0; a < 3; ++a) {
    const double lo = std::max(0.0, std::ceil(mn[a] - kHair));
    const double hi = std::min(double(labels.dims[a] - 1), std::floor(mx[a] + kHair));
    if (lo > hi) return IndexBox{};
    b.lo[a] = int(lo);
    b.hi[a] = int(hi);
  }
  return b;
}

// Calls clear(c_mm) for every voxel of the box in parallel over slices and zeroes the voxel when it
// returns true. Only non-zero voxels are tested.
template <class Test>
void clear_where(LabelVolume& labels, const IndexBox& box, int threads, const Test& inside) {
  if (box.empty()) return;
  const Eigen::Vector3d step_i = labels.direction.col(0) * labels.spacing_mm[0];
  parallel_for(long(box.hi[2] - box.lo[2] + 1), 1, threads, [&](long b, long e) {
    for (long kk = b; kk < e; ++kk) {
      const int k = box.lo[2] + int(kk);
      for (int j = box.lo[1]; j <= box.hi[1]; ++j) {
        const Eigen::Vector3d row0 = labels.position_mm(0, j, k);
        uint16_t* row = labels.labels.data() + labels.index(0, j, k);
        for (int i = box.lo[0]; i <= box.hi[0]; ++i) {
          if (row[i] == 0) continue;
          if (inside(Eigen::Vector3d(row0 + double(i) * step_i))) row[i] = 0;
        }
      }
    }
  });
}

// Squared distance from p to the segment [a, b].
double dist2_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  double t = len2 > 0 ? (p - a).dot(ab) / len2 : 0.0;
  t = std::clamp(t, 0.0, 1.0);
  return (p - (a + t * ab)).squaredNorm();
}

// The parallelogram {a + s e1 + t e2 : s, t in [0, 1]} and the squared distance of a point to it.
struct Parallelogram {
  Eigen::Vector3d a, e1, e2;
  Eigen::Matrix2d gram_inv = Eigen::Matrix2d::Zero();
  bool degenerate = true;

  Parallelogram(const Eigen::Vector3d& a_, const Eigen::Vector3d& e1_, const Eigen::Vector3d& e2_)
      : a(a_), e1(e1_), e2(e2_) {
    Eigen::Matrix2d g;
    g << e1.dot(e1), e1.dot(e2), e1.dot(e2), e2.dot(e2);
    const double det = g.determinant();
    // Degenerate (segment parallel to the sweep, or of zero length): the distance is then the
    // distance to its edges.
    if (det > 1e-12 * std::max(1e-300, g(0, 0) * g(1, 1))) {
      gram_inv = g.inverse();
      degenerate = false;
    }
  }

  double dist2(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d d = p - a;
    if (!degenerate) {
      const Eigen::Vector2d st = gram_inv * Eigen::Vector2d(d.dot(e1), d.dot(e2));
      if (st[0] >= 0 && st[0] <= 1 && st[1] >= 0 && st[1] <= 1)
        return (d - st[0] * e1 - st[1] * e2).squaredNorm();
    }
    // Outside the parallelogram's projection (or degenerate): the nearest point is on an edge.
    const Eigen::Vector3d b = a + e1, c = a + e2, dd = b + e2;
    return std::min({dist2_segment(p, a, b), dist2_segment(p, c, dd), dist2_segment(p, a, c), dist2_segment(p, b, dd)});
  }
};

// Even-odd point-in-polygon test in 2D.
bool inside_polygon(const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& q) {
  bool in = false;
  for (size_t a = 0, b = poly.size() - 1; a < poly.size(); b = a++) {
    const Eigen::Vector2d& pa = poly[a];
    const Eigen::Vector2d& pb = poly[b];
    if ((pa.y() > q.y()) != (pb.y() > q.y())) {
      const double x = pb.x() + (q.y() - pb.y()) * (pa.x() - pb.x()) / (pa.y() - pb.y());
      if (q.x() < x) in = !in;
    }
  }
  return in;
}

// Two unit vectors completing the unit normal n to a right-handed orthonormal basis.
void plane_basis(const Eigen::Vector3d& n, Eigen::Vector3d& u, Eigen::Vector3d& v) {
  const Eigen::Vector3d helper = std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  u = n.cross(helper).normalized();
  v = n.cross(u);
}

// Scanline runs of non-zero voxels: run r covers voxels [start, end) of row row_of(r).
struct Run {
  int start, end;
};

uint32_t find_root(std::vector<uint32_t>& parent, uint32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

// Joins the sets of a and b, keeping the smaller root (so every parent index is <= its child's).
void unite(std::vector<uint32_t>& parent, uint32_t a, uint32_t b) {
  a = find_root(parent, a);
  b = find_root(parent, b);
  if (a == b) return;
  if (a < b)
    parent[b] = a;
  else
    parent[a] = b;
}

// Unites every pair of overlapping runs between two rows (runs sorted by start, disjoint).
void unite_rows(std::vector<uint32_t>& parent, const std::vector<Run>& runs, size_t a0, size_t a1, size_t b0, size_t b1) {
  size_t a = a0, b = b0;
  while (a < a1 && b < b1) {
    if (runs[a].end > runs[b].start && runs[b].end > runs[a].start) unite(parent, uint32_t(a), uint32_t(b));
    if (runs[a].end < runs[b].end)
      ++a;
    else
      ++b;
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// LabelVolume

Eigen::Vector3d LabelVolume::position_mm(double i, double j, double k) const {
  return origin_mm + direction * Eigen::Vector3d(i * spacing_mm.x(), j * spacing_mm.y(), k * spacing_mm.z());
}

Eigen::Vector3d LabelVolume::index_of(const Eigen::Vector3d& p_ct_mm) const {
  return (direction.transpose() * (p_ct_mm - origin_mm)).cwiseQuotient(spacing_mm);
}

size_t LabelVolume::count(uint16_t label) const {
  return size_t(std::count(labels.begin(), labels.end(), label));
}

void LabelVolume::validate() const {
  for (int a = 0; a < 3; ++a) {
    if (dims[a] <= 0) throw ArgumentError("label volume dimension " + std::to_string(a) + " is " + std::to_string(dims[a]));
    if (!(std::isfinite(spacing_mm[a]) && spacing_mm[a] > 0.0))
      throw ArgumentError("label volume spacing along axis " + std::to_string(a) + " is " + str(spacing_mm[a]) +
                          " mm (must be positive)");
  }
  if (!origin_mm.allFinite()) throw ArgumentError("label volume origin is not finite");
  if (!direction.allFinite() || !(direction.transpose() * direction).isIdentity(1e-4))
    throw ArgumentError("label volume direction cosines are not orthonormal");
  if (labels.size() != voxel_count())
    throw ArgumentError("label volume holds " + std::to_string(labels.size()) + " labels, dimensions need " +
                        std::to_string(voxel_count()));
}

// ---------------------------------------------------------------------------------------------
// Bone mask

LabelVolume bone_mask(const Volume& ct, float lo_hu, float hi_hu, double iso_spacing_mm, int threads) {
  ct.validate();
  if (!std::isfinite(lo_hu)) throw ArgumentError("bone threshold low = " + str(lo_hu) + " HU is not finite");
  if (!std::isfinite(hi_hu)) throw ArgumentError("bone threshold high = " + str(hi_hu) + " HU is not finite");
  if (lo_hu > hi_hu)
    throw ArgumentError("bone threshold low = " + str(lo_hu) + " HU is above high = " + str(hi_hu) + " HU");
  if (!std::isfinite(iso_spacing_mm) || iso_spacing_mm < 0)
    throw ArgumentError("label grid spacing = " + str(iso_spacing_mm) + " mm (must be 0 for the CT grid, or positive)");

  LabelVolume out;
  out.origin_mm = ct.origin_mm;
  out.direction = ct.direction;
  if (iso_spacing_mm == 0) {
    out.dims = ct.dims;
    out.spacing_mm = ct.spacing_mm;
  } else {
    double count = 1;
    for (int a = 0; a < 3; ++a) {
      const double n = std::floor(double(ct.dims[a] - 1) * ct.spacing_mm[a] / iso_spacing_mm + 1e-9) + 1;
      count *= n;
      if (n > 2e9 || count > double(kMaxLabelVoxels))
        throw ArgumentError("label grid spacing = " + str(iso_spacing_mm) + " mm makes a grid of over " +
                            std::to_string(kMaxLabelVoxels) + " voxels (choose a coarser spacing)");
      out.dims[a] = int(n);
    }
    out.spacing_mm = Eigen::Vector3d::Constant(iso_spacing_mm);
  }
  if (out.voxel_count() > kMaxLabelVoxels)
    throw ArgumentError("label grid of " + std::to_string(out.voxel_count()) + " voxels is over the limit of " +
                        std::to_string(kMaxLabelVoxels));
  out.labels.assign(out.voxel_count(), 0);

  const int nx = out.dims[0], ny = out.dims[1], nz = out.dims[2];
  if (iso_spacing_mm == 0) {
    parallel_for(nz, 1, threads, [&](long b, long e) {
      const size_t slice = size_t(nx) * size_t(ny);
      for (size_t v = size_t(b) * slice; v < size_t(e) * slice; ++v) {
        const float hu = float(ct.voxels[v]);
        out.labels[v] = (hu >= lo_hu && hu <= hi_hu) ? 1 : 0;
      }
    });
    return out;
  }

  // Per axis: the lower CT index and the weight of the upper one for each new index.
  std::array<std::vector<int>, 3> i0;
  std::array<std::vector<int>, 3> i1;
  std::array<std::vector<float>, 3> w;
  for (int a = 0; a < 3; ++a) {
    const int n_ct = ct.dims[a];
    i0[a].resize(size_t(out.dims[a]));
    i1[a].resize(size_t(out.dims[a]));
    w[a].resize(size_t(out.dims[a]));
    for (int x = 0; x < out.dims[a]; ++x) {
      const double f = double(x) * iso_spacing_mm / ct.spacing_mm[a];
      const int lo = std::clamp(int(std::floor(f)), 0, n_ct - 1);
      i0[a][size_t(x)] = lo;
      i1[a][size_t(x)] = std::min(lo + 1, n_ct - 1);
      w[a][size_t(x)] = float(std::clamp(f - double(lo), 0.0, 1.0));
    }
  }
  // Trilinear interpolation done separably: per output slice, the two CT slices blended along k;
  // per output row, two rows of that blended along j; then each voxel along i.
  const size_t cnx = size_t(ct.dims[0]), cny = size_t(ct.dims[1]), cslice = cnx * cny;
  auto lerp = [](float p, float q, float t) { return p + (q - p) * t; };
  parallel_for(nz, 1, threads, [&](long b, long e) {
    std::vector<float> zslice(cslice), yrow(cnx);
    for (long kl = b; kl < e; ++kl) {
      const size_t k = size_t(kl);
      const float wz = w[2][k];
      const int16_t* s0 = ct.voxels.data() + size_t(i0[2][k]) * cslice;
      const int16_t* s1 = ct.voxels.data() + size_t(i1[2][k]) * cslice;
      for (size_t v = 0; v < cslice; ++v) zslice[v] = lerp(float(s0[v]), float(s1[v]), wz);
      for (int j = 0; j < ny; ++j) {
        const float wy = w[1][size_t(j)];
        const float* r0 = zslice.data() + size_t(i0[1][size_t(j)]) * cnx;
        const float* r1 = zslice.data() + size_t(i1[1][size_t(j)]) * cnx;
        for (size_t i = 0; i < cnx; ++i) yrow[i] = lerp(r0[i], r1[i], wy);
        uint16_t* dst = out.labels.data() + out.index(0, j, int(k));
        for (int i = 0; i < nx; ++i) {
          const float hu = lerp(yrow[size_t(i0[0][size_t(i)])], yrow[size_t(i1[0][size_t(i)])], w[0][size_t(i)]);
          dst[i] = (hu >= lo_hu && hu <= hi_hu) ? 1 : 0;
        }
      }
    }
  });
  return out;
}

float ct_value_at_label_voxel(const Volume& ct, const LabelVolume& labels, int i, int j, int k) {
  if (labels.dims == ct.dims && labels.spacing_mm == ct.spacing_mm) return float(ct.at(i, j, k));
  std::array<int, 3> i0{}, i1{};
  std::array<float, 3> w{};
  const std::array<int, 3> x{i, j, k};
  for (size_t a = 0; a < 3; ++a) {
    const double f = double(x[a]) * labels.spacing_mm[int(a)] / ct.spacing_mm[int(a)];
    i0[a] = std::clamp(int(std::floor(f)), 0, ct.dims[a] - 1);
    i1[a] = std::min(i0[a] + 1, ct.dims[a] - 1);
    w[a] = float(std::clamp(f - double(i0[a]), 0.0, 1.0));
  }
  // The same order of blends as bone_mask: along k, then j, then i.
  auto lerp = [](float p, float q, float t) { return p + (q - p) * t; };
  auto z_at = [&](int ii, int jj) { return lerp(float(ct.at(ii, jj, i0[2])), float(ct.at(ii, jj, i1[2])), w[2]); };
  auto y_at = [&](int ii) { return lerp(z_at(ii, i0[1]), z_at(ii, i1[1]), w[1]); };
  return lerp(y_at(i0[0]), y_at(i1[0]), w[0]);
}

// ---------------------------------------------------------------------------------------------
// Cuts

double grid_kerf_mm(const LabelVolume& labels, const Eigen::Vector3d& normal, double kerf_mm) {
  const Eigen::Vector3d n = normal.normalized();
  double step = 0;
  for (int a = 0; a < 3; ++a) step = std::max(step, std::abs(n.dot(labels.direction.col(a))) * labels.spacing_mm[a]);
  return std::max(kerf_mm, step);
}

void apply_cut(LabelVolume& labels, const PlaneCut& cut, int threads) {
  labels.validate();
  if (!cut.point_mm.allFinite()) throw ArgumentError("cutting plane point " + vec_str(cut.point_mm) + " is not finite");
  if (!cut.normal.allFinite() || !(cut.normal.norm() > 1e-12))
    throw ArgumentError("cutting plane normal " + vec_str(cut.normal) + " is zero or not finite");
  if (!(std::isfinite(cut.kerf_mm) && cut.kerf_mm > 0))
    throw ArgumentError("cutting plane kerf = " + str(cut.kerf_mm) + " mm (must be positive)");
  if (!(std::isfinite(cut.radius_mm) && cut.radius_mm >= 0))
    throw ArgumentError("cutting plane radius = " + str(cut.radius_mm) + " mm (must be positive, or 0 with a polygon)");
  const bool disc = cut.radius_mm > 0, poly = !cut.polygon_mm.empty();
  if (disc && poly)
    throw ArgumentError("cutting plane has both a radius (" + str(cut.radius_mm) + " mm) and a polygon; give one bound");
  if (!disc && !poly)
    throw ArgumentError("cutting plane is unbounded: give a radius > 0 or a polygon of >= 3 points");

  const Eigen::Vector3d n = cut.normal.normalized();
  const double h = 0.5 * grid_kerf_mm(labels, n, cut.kerf_mm);  // never thinner than a voxel step: no bridges
  Eigen::Vector3d u, v;
  plane_basis(n, u, v);

  Eigen::Vector3d mn = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d mx = -mn;
  std::vector<Eigen::Vector2d> poly2;
  if (disc) {
    const Eigen::Vector3d c = labels.index_of(cut.point_mm);
    for (int a = 0; a < 3; ++a) {
      const double cosa = n.dot(labels.direction.col(a));
      const double ext_mm = cut.radius_mm * std::sqrt(std::max(0.0, 1.0 - cosa * cosa)) + h * std::abs(cosa);
      mn[a] = c[a] - ext_mm / labels.spacing_mm[a];
      mx[a] = c[a] + ext_mm / labels.spacing_mm[a];
    }
  } else {
    if (cut.polygon_mm.size() < 3)
      throw ArgumentError("cutting plane polygon has " + std::to_string(cut.polygon_mm.size()) + " points (needs >= 3)");
    double area2 = 0;
    for (size_t p = 0; p < cut.polygon_mm.size(); ++p) {
      const Eigen::Vector3d& q = cut.polygon_mm[p];
      if (!q.allFinite()) throw ArgumentError("cutting plane polygon point " + std::to_string(p) + " is not finite");
      const Eigen::Vector3d d = q - cut.point_mm;
      const Eigen::Vector3d on_plane = q - n.dot(d) * n;
      poly2.emplace_back(u.dot(d), v.dot(d));
      for (double s : {-h, h}) {
        const Eigen::Vector3d c = labels.index_of(on_plane + s * n);
        mn = mn.cwiseMin(c);
        mx = mx.cwiseMax(c);
      }
    }
    for (size_t a = 0, b = poly2.size() - 1; a < poly2.size(); b = a++)
      area2 += poly2[b].x() * poly2[a].y() - poly2[a].x() * poly2[b].y();
    if (!(std::abs(area2) > 1e-9)) throw ArgumentError("cutting plane polygon encloses no area once projected onto the plane");
  }

  const IndexBox box = clip_box(labels, mn, mx);
  const double r2 = cut.radius_mm * cut.radius_mm;
  clear_where(labels, box, threads, [&](const Eigen::Vector3d& c) {
    const Eigen::Vector3d d = c - cut.point_mm;
    if (std::abs(n.dot(d)) > h) return false;
    const Eigen::Vector2d q(u.dot(d), v.dot(d));
    return disc ? q.squaredNorm() <= r2 : inside_polygon(poly2, q);
  });
}

void apply_cut(LabelVolume& labels, const CurveCut& cut, int threads) {
  labels.validate();
  if (cut.points_mm.size() < 2)
    throw ArgumentError("cutting curve has " + std::to_string(cut.points_mm.size()) + " points (needs >= 2)");
  for (size_t p = 0; p < cut.points_mm.size(); ++p)
    if (!cut.points_mm[p].allFinite()) throw ArgumentError("cutting curve point " + std::to_string(p) + " is not finite");
  if (!cut.direction.allFinite() || !(cut.direction.norm() > 1e-12))
    throw ArgumentError("cutting curve direction " + vec_str(cut.direction) + " is zero or not finite");
  if (!(std::isfinite(cut.depth_mm) && cut.depth_mm > 0))
    throw ArgumentError("cutting curve depth = " + str(cut.depth_mm) + " mm (must be positive)");
  if (!(std::isfinite(cut.kerf_mm) && cut.kerf_mm > 0))
    throw ArgumentError("cutting curve kerf = " + str(cut.kerf_mm) + " mm (must be positive)");

  const Eigen::Vector3d sweep = cut.direction.normalized() * cut.depth_mm;
  const size_t np = cut.points_mm.size();
  const size_t segments = cut.closed ? np : np - 1;
  for (size_t s = 0; s < segments; ++s) {
    const Eigen::Vector3d& a = cut.points_mm[s];
    const Eigen::Vector3d& b = cut.points_mm[(s + 1) % np];
    const Parallelogram quad(a, b - a, sweep);
    // The slab about this parallelogram is never thinner than a voxel step along its normal.
    const Eigen::Vector3d normal = (b - a).cross(sweep);
    const double h = 0.5 * (quad.degenerate || !(normal.norm() > 0) ? cut.kerf_mm : grid_kerf_mm(labels, normal, cut.kerf_mm));
    const double h2 = h * h;
    const Eigen::Vector3d pad = Eigen::Vector3d::Constant(h).cwiseQuotient(labels.spacing_mm);
    Eigen::Vector3d mn = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d mx = -mn;
    for (const Eigen::Vector3d& corner : {a, b, Eigen::Vector3d(a + sweep), Eigen::Vector3d(b + sweep)}) {
      const Eigen::Vector3d c = labels.index_of(corner);
      mn = mn.cwiseMin(c);
      mx = mx.cwiseMax(c);
    }
    clear_where(labels, clip_box(labels, mn - pad, mx + pad), threads,
                [&](const Eigen::Vector3d& c) { return quad.dist2(c) <= h2; });
  }
}

// ---------------------------------------------------------------------------------------------
// Split

SplitReport split(LabelVolume& labels, double min_fragment_mm3, FragmentPolicy policy, double contact_gap_mm,
                  int threads) {
  labels.validate();
  if (!(std::isfinite(min_fragment_mm3) && min_fragment_mm3 >= 0))
    throw ArgumentError("minimum fragment volume = " + str(min_fragment_mm3) + " mm^3 (must be >= 0)");
  if (!(std::isfinite(contact_gap_mm) && contact_gap_mm >= 0))
    throw ArgumentError("fragment contact gap = " + str(contact_gap_mm) + " mm (must be >= 0)");

  const int nx = labels.dims[0], ny = labels.dims[1], nz = labels.dims[2];
  const size_t rows = size_t(ny) * size_t(nz);
  const uint16_t* lab = labels.labels.data();

  // 1. Scanline runs of non-zero voxels, counted then filled, in parallel over slices. Runs are
  //    numbered in memory order, so a smaller run id means an earlier first voxel.
  std::vector<size_t> row_first(rows + 1, 0);
  parallel_for(nz, 1, threads, [&](long b, long e) {
    for (size_t r = size_t(b) * size_t(ny); r < size_t(e) * size_t(ny); ++r) {
      const uint16_t* row = lab + r * size_t(nx);
      size_t c = 0;
      for (int i = 0; i < nx; ++i)
        if (row[i] != 0 && (i == 0 || row[i - 1] == 0)) ++c;
      row_first[r + 1] = c;
    }
  });
  for (size_t r = 0; r < rows; ++r) row_first[r + 1] += row_first[r];
  const size_t run_count = row_first[rows];
  if (run_count >= size_t(std::numeric_limits<uint32_t>::max()))
    throw ArgumentError("label volume has too many bone runs (" + std::to_string(run_count) + ") to split");
  std::vector<Run> runs(run_count);
  parallel_for(nz, 1, threads, [&](long b, long e) {
    for (size_t r = size_t(b) * size_t(ny); r < size_t(e) * size_t(ny); ++r) {
      const uint16_t* row = lab + r * size_t(nx);
      size_t o = row_first[r];
      for (int i = 0; i < nx;) {
        if (row[i] == 0) {
          ++i;
          continue;
        }
        const int s = i;
        while (i < nx && row[i] != 0) ++i;
        runs[o++] = Run{s, i};
      }
    }
  });

  // 2. Union-find over runs (6-connectivity: runs in neighbouring rows of a slice, and in the same
  //    row of neighbouring slices, are joined where their voxel ranges overlap). Within a slice the
  //    sets stay inside the slice's run ids, so slices run in parallel; then slices are joined in
  //    order. Roots are always the smallest run id of their set, whatever the order of unions.
  std::vector<uint32_t> parent(run_count);
  for (size_t r = 0; r < run_count; ++r) parent[r] = uint32_t(r);
  parallel_for(nz, 1, threads, [&](long b, long e) {
    for (long k = b; k < e; ++k)
      for (int j = 1; j < ny; ++j) {
        const size_t r = size_t(k) * size_t(ny) + size_t(j);
        unite_rows(parent, runs, row_first[r - 1], row_first[r], row_first[r], row_first[r + 1]);
      }
  });
  for (int k = 1; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      const size_t r = size_t(k) * size_t(ny) + size_t(j), q = r - size_t(ny);
      unite_rows(parent, runs, row_first[q], row_first[q + 1], row_first[r], row_first[r + 1]);
    }
  // Flatten: parent[r] <= r, so one pass in increasing order leaves every run pointing at its root.
  for (size_t r = 0; r < run_count; ++r) parent[r] = parent[parent[r]];

  // 3. Components (numbered by root, i.e. by first voxel), their sizes and index-space sums.
  std::vector<uint32_t> comp_of_root(run_count, 0);
  struct Comp {
    size_t voxels = 0;
    Eigen::Vector3d sum_ijk = Eigen::Vector3d::Zero();
  };
  std::vector<Comp> comps;
  std::vector<uint32_t> comp(run_count);
  for (size_t r = 0, row = 0; r < run_count; ++r) {
    while (row_first[row + 1] <= r) ++row;
    if (parent[r] == r) {
      comp_of_root[r] = uint32_t(comps.size());
      comps.emplace_back();
    }
    const uint32_t c = comp_of_root[parent[r]];
    comp[r] = c;
    const double len = double(runs[r].end - runs[r].start);
    Comp& cc = comps[c];
    cc.voxels += size_t(runs[r].end - runs[r].start);
    cc.sum_ijk += Eigen::Vector3d(len * 0.5 * double(runs[r].start + runs[r].end - 1), len * double(row % size_t(ny)),
                                  len * double(row / size_t(ny)));
  }
  comp_of_root.clear();
  comp_of_root.shrink_to_fit();

  const double vv = labels.voxel_volume_mm3();
  const size_t nc = comps.size();
  std::vector<char> is_fragment(nc, 0);
  for (size_t c = 0; c < nc; ++c) is_fragment[c] = double(comps[c].voxels) * vv < min_fragment_mm3 ? 1 : 0;

  // 4. Where each fragment goes: kNone = dropped, else the component it merges into.
  constexpr uint32_t kNone = std::numeric_limits<uint32_t>::max();
  std::vector<uint32_t> target(nc, kNone);
  for (size_t c = 0; c < nc; ++c)
    if (!is_fragment[c]) target[c] = uint32_t(c);
  if (policy == FragmentPolicy::MergeIntoLargestNeighbour) {
    // The component holding voxel (i, j, k), which must be non-zero: binary search in its row.
    auto comp_at = [&](int i, int j, int k) -> uint32_t {
      const size_t r = size_t(k) * size_t(ny) + size_t(j);
      const auto first = runs.begin() + std::ptrdiff_t(row_first[r]);
      const auto last = runs.begin() + std::ptrdiff_t(row_first[r + 1]);
      const auto it = std::upper_bound(first, last, i, [](int x, const Run& run) { return x < run.start; }) - 1;
      return comp[size_t(it - runs.begin())];
    };
    std::array<int, 3> reach{};
    for (int a = 0; a < 3; ++a) reach[a] = 1 + int(std::floor(contact_gap_mm / labels.spacing_mm[a] + 1e-9));
    const std::array<std::array<int, 3>, 6> steps{{{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}}};
    std::map<uint32_t, std::map<uint32_t, size_t>> contacts;  // fragment -> segment -> faces
    for (size_t r = 0, row = 0; r < run_count; ++r) {
      while (row_first[row + 1] <= r) ++row;
      const uint32_t self = comp[r];
      if (!is_fragment[self]) continue;
      const int j = int(row % size_t(ny)), k = int(row / size_t(ny));
      for (int i = runs[r].start; i < runs[r].end; ++i)
        for (int d = 0; d < 6; ++d) {
          const int axis = d / 2;
          for (int s = 1; s <= reach[axis]; ++s) {
            const int x = i + s * steps[size_t(d)][0], y = j + s * steps[size_t(d)][1], z = k + s * steps[size_t(d)][2];
            if (!labels.contains(x, y, z)) break;
            if (labels.at(x, y, z) == 0) continue;
            const uint32_t other = comp_at(x, y, z);
            if (other != self && !is_fragment[other]) ++contacts[self][other];
            break;
          }
        }
    }
    for (const auto& [frag, faces] : contacts) {
      uint32_t best = kNone;
      size_t best_faces = 0;
      for (const auto& [seg, f] : faces) {
        const bool better = f > best_faces ||
                            (f == best_faces && best != kNone &&
                             (comps[seg].voxels > comps[best].voxels || (comps[seg].voxels == comps[best].voxels && seg < best)));
        if (better) {
          best = seg;
          best_faces = f;
        }
      }
      target[frag] = best;
    }
  }

  // 5. Final segments: sizes including merged fragments, ordered by size then first voxel.
  std::vector<size_t> final_voxels(nc, 0);
  std::vector<Eigen::Vector3d> final_sum(nc, Eigen::Vector3d::Zero());
  for (size_t c = 0; c < nc; ++c)
    if (target[c] != kNone) {
      final_voxels[target[c]] += comps[c].voxels;
      final_sum[target[c]] += comps[c].sum_ijk;
    }
  std::vector<uint32_t> seg_order, frag_order;
  for (size_t c = 0; c < nc; ++c) (is_fragment[c] ? frag_order : seg_order).push_back(uint32_t(c));
  if (seg_order.size() > 65535)
    throw ArgumentError("the split gives " + std::to_string(seg_order.size()) +
                        " segments, more than 65535 labels (raise the minimum fragment volume)");
  std::stable_sort(seg_order.begin(), seg_order.end(),
                   [&](uint32_t a, uint32_t b) { return final_voxels[a] > final_voxels[b]; });
  std::stable_sort(frag_order.begin(), frag_order.end(),
                   [&](uint32_t a, uint32_t b) { return comps[a].voxels > comps[b].voxels; });
  std::vector<uint16_t> label_of_comp(nc, 0);
  SplitReport report;
  report.policy = policy;
  for (size_t s = 0; s < seg_order.size(); ++s) {
    const uint32_t c = seg_order[s];
    label_of_comp[c] = uint16_t(s + 1);
    Segment seg;
    seg.label = uint16_t(s + 1);
    seg.voxels = final_voxels[c];
    seg.volume_mm3 = double(seg.voxels) * vv;
    const Eigen::Vector3d m = final_sum[c] / double(seg.voxels);
    seg.centroid_mm = labels.position_mm(m.x(), m.y(), m.z());
    report.segments.push_back(seg);
  }
  for (size_t c = 0; c < nc; ++c)
    if (is_fragment[c] && target[c] != kNone) label_of_comp[c] = label_of_comp[target[c]];
  for (const uint32_t c : frag_order) {
    Segment f;
    f.label = label_of_comp[c];
    f.voxels = comps[c].voxels;
    f.volume_mm3 = double(f.voxels) * vv;
    const Eigen::Vector3d m = comps[c].sum_ijk / double(f.voxels);
    f.centroid_mm = labels.position_mm(m.x(), m.y(), m.z());
    report.fragments.push_back(f);
  }

  // 6. Write the labels run by run, in parallel over slices.
  parallel_for(nz, 1, threads, [&](long b, long e) {
    for (size_t row = size_t(b) * size_t(ny); row < size_t(e) * size_t(ny); ++row) {
      uint16_t* dst = labels.labels.data() + row * size_t(nx);
      for (size_t r = row_first[row]; r < row_first[row + 1]; ++r)
        std::fill(dst + runs[r].start, dst + runs[r].end, label_of_comp[comp[r]]);
    }
  });
  return report;
}

// ---------------------------------------------------------------------------------------------
// Surfaces and look-up

Mesh segment_surface(const LabelVolume& labels, uint16_t label, int threads, int smooth_iterations, Progress* progress) {
  labels.validate();
  if (label == 0) throw ArgumentError("segment label 0 is the background, not a segment");
  if (smooth_iterations < 0)
    throw ArgumentError("segment surface smoothing iterations = " + std::to_string(smooth_iterations) + " (must be >= 0)");
  const int nx = labels.dims[0], ny = labels.dims[1], nz = labels.dims[2];

  // Bounding box of the label, per slice in parallel.
  std::vector<IndexBox> per_slice(static_cast<size_t>(nz));
  parallel_for(nz, 1, threads, [&](long b, long e) {
    for (long k = b; k < e; ++k) {
      IndexBox bx;
      bx.lo = {nx, ny, int(k)};
      bx.hi = {-1, -1, int(k)};
      for (int j = 0; j < ny; ++j) {
        const uint16_t* row = labels.labels.data() + labels.index(0, j, int(k));
        for (int i = 0; i < nx; ++i)
          if (row[i] == label) {
            bx.lo[0] = std::min(bx.lo[0], i);
            bx.hi[0] = std::max(bx.hi[0], i);
            bx.lo[1] = std::min(bx.lo[1], j);
            bx.hi[1] = std::max(bx.hi[1], j);
          }
      }
      per_slice[size_t(k)] = bx;
    }
  });
  IndexBox box;
  box.lo = {nx, ny, nz};
  box.hi = {-1, -1, -1};
  for (const IndexBox& bx : per_slice)
    if (bx.hi[0] >= 0)
      for (int a = 0; a < 3; ++a) {
        box.lo[a] = std::min(box.lo[a], bx.lo[a]);
        box.hi[a] = std::max(box.hi[a], bx.hi[a]);
      }
  if (box.empty()) throw ArgumentError("segment label " + std::to_string(label) + " is not in the label volume");

  // The binary volume of the box plus a one-voxel margin (clipped; pad_border closes the rest).
  constexpr int kMargin = 1;
  Volume bin;
  for (int a = 0; a < 3; ++a) {
    box.lo[a] = std::max(0, box.lo[a] - kMargin);
    box.hi[a] = std::min(labels.dims[a] - 1, box.hi[a] + kMargin);
    bin.dims[a] = box.hi[a] - box.lo[a] + 1;
  }
  bin.spacing_mm = labels.spacing_mm;
  bin.direction = labels.direction;
  bin.origin_mm = labels.position_mm(box.lo[0], box.lo[1], box.lo[2]);
  bin.voxels.assign(bin.voxel_count(), -100);
  parallel_for(bin.dims[2], 1, threads, [&](long b, long e) {
    for (long kk = b; kk < e; ++kk)
      for (int jj = 0; jj < bin.dims[1]; ++jj) {
        const uint16_t* src = labels.labels.data() + labels.index(box.lo[0], box.lo[1] + jj, box.lo[2] + int(kk));
        int16_t* dst = bin.voxels.data() + bin.index(0, jj, int(kk));
        for (int ii = 0; ii < bin.dims[0]; ++ii)
          if (src[ii] == label) dst[ii] = 100;
      }
  });

  IsoSurfaceOptions opt;
  opt.iso = 0.0f;
  opt.pad_border = true;
  opt.compute_normals = true;
  opt.threads = threads;
  opt.progress = progress;
  Mesh mesh = extract_isosurface(bin, opt);
  if (smooth_iterations > 0) mesh = smooth_taubin(mesh, smooth_iterations);
  return mesh;
}

uint16_t label_at(const LabelVolume& labels, const Eigen::Vector3d& p_mm, double search_radius_mm) {
  labels.validate();
  if (!p_mm.allFinite()) throw ArgumentError("label look-up point " + vec_str(p_mm) + " is not finite");
  if (!(std::isfinite(search_radius_mm) && search_radius_mm >= 0))
    throw ArgumentError("label search radius = " + str(search_radius_mm) + " mm (must be >= 0)");
  const Eigen::Vector3d f = labels.index_of(p_mm);
  const int ci = int(std::lround(f.x())), cj = int(std::lround(f.y())), ck = int(std::lround(f.z()));
  if (std::abs(f.x()) < 1e9 && std::abs(f.y()) < 1e9 && std::abs(f.z()) < 1e9 && labels.contains(ci, cj, ck) &&
      labels.at(ci, cj, ck) != 0)
    return labels.at(ci, cj, ck);

  const Eigen::Vector3d pad = Eigen::Vector3d::Constant(search_radius_mm).cwiseQuotient(labels.spacing_mm);
  const IndexBox box = clip_box(labels, f - pad, f + pad);
  if (box.empty()) return 0;
  const double r2 = search_radius_mm * search_radius_mm;
  struct Tally {
    size_t count = 0;
    double nearest2 = std::numeric_limits<double>::infinity();
  };
  std::map<uint16_t, Tally> tally;
  for (int k = box.lo[2]; k <= box.hi[2]; ++k)
    for (int j = box.lo[1]; j <= box.hi[1]; ++j)
      for (int i = box.lo[0]; i <= box.hi[0]; ++i) {
        const uint16_t l = labels.at(i, j, k);
        if (l == 0) continue;
        const double d2 = (labels.position_mm(i, j, k) - p_mm).squaredNorm();
        if (d2 > r2) continue;
        Tally& t = tally[l];
        ++t.count;
        t.nearest2 = std::min(t.nearest2, d2);
      }
  uint16_t best = 0;
  Tally best_t;
  for (const auto& [l, t] : tally)
    if (best == 0 || t.count > best_t.count || (t.count == best_t.count && t.nearest2 < best_t.nearest2)) {
      best = l;
      best_t = t;
    }
  return best;
}

}  // namespace og::plan
