// The figures of a collision query (options.figures): which vertices of each mesh lie inside the
// other (exact ray parity, per patch of the surface between intersection curves), the largest
// distance from such a vertex to the other surface, and the volume inside both meshes integrated
// over vertical columns.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <string>

#include "collision_internal.h"
#include "engine/error.h"

namespace og::col {
namespace {

constexpr double kMargin_mm = 1e-5;  // node box slack, as in the descent
constexpr size_t kMaxColumns = size_t(1) << 34;  ///< 2^34 columns: far beyond any sane use
constexpr size_t kBandColumns = size_t(1) << 15;  ///< columns integrated together (cache-sized; threads share the bands)

/// One of the two meshes seen from A's frame: its hierarchy and its grid vertices there.
struct Side {
  const CollisionMesh::Impl* im = nullptr;
  const std::vector<P3>* grid = nullptr;  ///< vertices on the grid, A's frame
  const Motion* m = nullptr;              ///< B -> A, or null for A itself
  /// Node box in A's frame: centre, half extents (conservative).
  void box(uint32_t n, double c[3], double e[3]) const {
    const Node& nd = im->nodes[n];
    double lc[3], le[3];
    for (int k = 0; k < 3; ++k) lc[k] = 0.5 * (double(nd.lo[k]) + nd.hi[k]), le[k] = 0.5 * (double(nd.hi[k]) - nd.lo[k]);
    if (!m) {
      for (int k = 0; k < 3; ++k) c[k] = lc[k], e[k] = le[k] + kMargin_mm;
      return;
    }
    for (int i = 0; i < 3; ++i) {
      c[i] = m->r[i][0] * lc[0] + m->r[i][1] * lc[1] + m->r[i][2] * lc[2] + m->t[i];
      e[i] = std::fabs(m->r[i][0]) * le[0] + std::fabs(m->r[i][1]) * le[1] + std::fabs(m->r[i][2]) * le[2] + kMargin_mm;
    }
  }
  const P3& v(uint32_t i) const { return (*grid)[i]; }
  size_t vertex_count() const { return grid->size(); }
  const std::array<uint32_t, 3>& tri(uint32_t t) const { return im->mesh->triangles[t]; }
};

inline bool seg_hits_box(const P3& p, const P3& q, const double c[3], const double e[3]) {
  double t0 = 0, t1 = 1;
  for (int k = 0; k < 3; ++k) {
    const double o = p[k], d = q[k] - p[k], lo = c[k] - e[k], hi = c[k] + e[k];
    if (d == 0) {
      if (o < lo || o > hi) return false;
      continue;
    }
    double a = (lo - o) / d, b = (hi - o) / d;
    if (a > b) std::swap(a, b);
    t0 = std::max(t0, a), t1 = std::min(t1, b);
    if (t0 > t1) return false;
  }
  return true;
}

/// Ray parity of grid point p against the closed mesh `s`: +1 inside, 0 outside, -1 undecided (every
/// direction tried met an edge, a vertex or a plane containing the ray: p on the surface, say).
int inside(const Side& s, const P3& p, std::vector<uint32_t>& stack) {
  static const double kDirs[9][3] = {{0.5773, 0.5791, 0.5759},  {-0.6123, 0.4472, 0.6522}, {0.3312, -0.7791, 0.5323},
                                     {0.7071, 0.0311, -0.7064}, {-0.4181, -0.5772, -0.7013}, {0.1337, 0.9856, -0.1031},
                                     {-0.8812, 0.2711, -0.3871}, {0.2213, 0.3313, 0.9172},  {-0.3391, -0.9307, 0.1371}};
  double rc[3], re[3];
  s.box(0, rc, re);
  int votes_in = 0, votes = 0;
  for (int attempt = 0; attempt < 9 && votes < 3; ++attempt) {
    // Each direction turned into the octant of the box's nearest corner (short rays: fewer nodes),
    // and long enough to leave the box by 1 mm.
    double d[3], reach = INFINITY;
    for (int k = 0; k < 3; ++k) {
      const bool up = p[k] >= rc[k];
      d[k] = up ? std::fabs(kDirs[attempt][k]) : -std::fabs(kDirs[attempt][k]);
      const double to_face = std::max(0.0, up ? rc[k] + re[k] - p[k] : p[k] - (rc[k] - re[k]));
      reach = std::min(reach, (to_face + 1.0) / std::fabs(d[k]));  // 1 mm beyond that face
    }
    const P3 q{round_to_grid(p.x + d[0] * reach), round_to_grid(p.y + d[1] * reach), round_to_grid(p.z + d[2] * reach)};
    bool degenerate = false;
    int crossings = 0;
    stack.clear();
    stack.push_back(0);
    while (!stack.empty() && !degenerate) {
      const uint32_t n = stack.back();
      stack.pop_back();
      double c[3], e[3];
      s.box(n, c, e);
      if (!seg_hits_box(p, q, c, e)) continue;
      const Node& nd = s.im->nodes[n];
      if (nd.count == 0) {
        stack.push_back(nd.index);
        stack.push_back(n + 1);
        continue;
      }
      for (uint32_t i = 0; i < nd.count && !degenerate; ++i) {
        const auto& t = s.im->leaf_vtx[nd.index + i];
        const P3 &a = s.v(t[0]), &b = s.v(t[1]), &c3 = s.v(t[2]);
        const int sp = orient3d(a, b, c3, p), sq = orient3d(a, b, c3, q);
        if (sp == sq && sp != 0) continue;
        if (sp == 0 && sq == 0) {
          // The ray in the triangle's plane: undecided if it touches the triangle (a zero-area
          // triangle it touches also makes it pass an edge of the triangles around).
          const P3* tv[3] = {&a, &b, &c3};
          const P3* sv[3] = {&p, &q, &q};
          if (tri_tri_intersect(tv, sv)) degenerate = true;
          continue;
        }
        const int o0 = orient3d(p, q, a, b), o1 = orient3d(p, q, b, c3), o2 = orient3d(p, q, c3, a);
        const bool pos = o0 > 0 || o1 > 0 || o2 > 0, neg = o0 < 0 || o1 < 0 || o2 < 0;
        if (pos && neg) continue;  // the line passes outside the triangle
        if (sp == 0 || sq == 0 || o0 == 0 || o1 == 0 || o2 == 0) {
          degenerate = true;  // through an edge, a vertex, or starting on the triangle
          continue;
        }
        ++crossings;
      }
    }
    if (degenerate) continue;
    ++votes;
    votes_in += crossings & 1;
  }
  if (votes == 0) return -1;
  return 2 * votes_in > votes ? 1 : 0;
}

constexpr uint32_t kNoHint = UINT32_MAX;

/// An inside vertex and a triangle of the other mesh near it (kNoHint: none known), whose distance
/// bounds the vertex's depth at once.
struct Found {
  uint32_t v;
  uint32_t hint;
};

/// Squared distance from p to the surface of `s` (A's frame), stopping early once it is certainly
/// below `stop2` (then any value < stop2 is returned). `hint`: a triangle of `s` near p, tried
/// first (kNoHint: none).
double nearest2(const Side& s, const P3& p, double stop2, uint32_t hint, std::vector<std::pair<double, uint32_t>>& heap) {
  auto box_d2 = [&](uint32_t n) {
    double c[3], e[3];
    s.box(n, c, e);
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = std::fabs(p[k] - c[k]) - e[k];
      if (d > 0) d2 += d * d;
    }
    return d2;
  };
  auto tri_d2 = [&](const std::array<uint32_t, 3>& t) {
    const P3 x = closest_point_on_triangle(p, s.v(t[0]), s.v(t[1]), s.v(t[2]));
    return (x.x - p.x) * (x.x - p.x) + (x.y - p.y) * (x.y - p.y) + (x.z - p.z) * (x.z - p.z);
  };
  double best = INFINITY;
  if (hint != kNoHint) {
    best = tri_d2(s.tri(hint));
    if (best < stop2) return best;
  }
  heap.clear();
  heap.push_back({box_d2(0), 0});
  auto cmp = [](const std::pair<double, uint32_t>& x, const std::pair<double, uint32_t>& y) { return x.first > y.first; };
  while (!heap.empty()) {
    std::pop_heap(heap.begin(), heap.end(), cmp);
    const auto [d2, n] = heap.back();
    heap.pop_back();
    if (d2 >= best) break;
    const Node& nd = s.im->nodes[n];
    if (nd.count == 0) {
      for (uint32_t c : {n + 1, nd.index}) {
        const double cd = box_d2(c);
        if (cd < best) heap.push_back({cd, c}), std::push_heap(heap.begin(), heap.end(), cmp);
      }
      continue;
    }
    for (uint32_t i = 0; i < nd.count; ++i) {
      best = std::min(best, tri_d2(s.im->leaf_vtx[nd.index + i]));
    }
    if (best < stop2) return best;
  }
  return best;
}

/// The vertices of `self` inside closed mesh `other`, in the order found (each patch from its curve
/// inwards). The surface of `self` minus its triangles that meet `other` ("hit") falls into
/// patches, each wholly inside or outside; a patch with a vertex outside the other's box is
/// outside. A connected component of `self` without a hit triangle is one patch, decided by one
/// ray. In a component with hit triangles every patch touches one: the vertices of the hit
/// triangles and their neighbours across triangles that are not hit form groups, each within one
/// patch; one ray decides a group, and a group found inside is flooded to its whole patch (an
/// outside patch, most of the surface, is never walked).
std::vector<Found> inside_vertices(const Side& self, const Side& other, const std::vector<uint8_t>& tri_hit,
                                   const std::vector<std::pair<uint32_t, uint32_t>>& hit_partner) {
  const CollisionMesh::Impl& im = *self.im;
  const size_t nv = self.vertex_count();
  double oc[3], oe[3];
  other.box(0, oc, oe);
  auto in_box = [&](uint32_t v) {
    const P3& p = self.v(v);
    return std::fabs(p.x - oc[0]) <= oe[0] && std::fabs(p.y - oc[1]) <= oe[1] && std::fabs(p.z - oc[2]) <= oe[2];
  };
  enum : uint8_t { kNew = 0, kSeed, kGrouped, kOutside, kInside };
  std::vector<uint8_t> state(nv, kNew);
  std::vector<uint8_t> comp_hit(im.comp_start.size() - 1, 0);
  std::vector<Found> seeds;  // with a triangle of the other that their hit triangle meets
  for (const auto& [t, partner] : hit_partner)
    for (uint32_t v : self.tri(t)) {
      comp_hit[im.comp_of_vtx[v]] = 1;
      if (state[v] == kNew) state[v] = kSeed, seeds.push_back({v, partner});
    }
  std::sort(seeds.begin(), seeds.end(), [](const Found& x, const Found& y) { return x.v < y.v; });
  auto is_seed = [&](uint32_t v) {
    const auto it = std::lower_bound(seeds.begin(), seeds.end(), v, [](const Found& x, uint32_t y) { return x.v < y; });
    return it != seeds.end() && it->v == v;
  };
  std::vector<Found> out, group, flood;
  std::vector<uint32_t> stack;
  // Across the triangles around v that are not hit, to the other vertices: visit(w).
  auto around = [&](uint32_t v, auto&& visit) {
    for (uint32_t k = im.vtx_tri_start[v]; k < im.vtx_tri_start[v + 1]; ++k) {
      const uint32_t t = im.vtx_tri[k];
      if (tri_hit[t]) continue;
      for (uint32_t w : self.tri(t))
        if (w != v) visit(w);
    }
  };
  // Appends the vertices across u's triangles that are not hit, not taken yet, to `into` with u's
  // hint; `outside` becomes true when one is known to be outside or lies outside the other's box.
  auto reach = [&](const Found& u, std::vector<Found>& into, bool& outside) {
    around(u.v, [&](uint32_t w) {
      if (state[w] == kOutside) outside = true;
      if (state[w] != kNew && state[w] != kSeed) return;
      state[w] = kGrouped;
      into.push_back({w, u.hint});
      outside |= !in_box(w);
    });
  };
  // The first decided ray of up to three of the vertices (-1: undecided).
  auto ray = [&](const std::vector<Found>& from) {
    int tries = 0;
    for (const Found& f : from) {
      const int r = inside(other, self.v(f.v), stack);
      if (r >= 0 || ++tries == 3) return r;
    }
    return -1;
  };
  for (const Found& s : seeds) {
    if (state[s.v] != kSeed) continue;  // grouped or decided already
    // The group: seeds linked through their neighbours; neighbours that are not seeds end it. A
    // vertex found from another takes its hint.
    group.assign(1, s);
    state[s.v] = kGrouped;
    bool outside = !in_box(s.v);
    for (size_t g = 0; g < group.size(); ++g) {
      const Found u = group[g];
      if (g > 0 && !is_seed(u.v)) continue;
      reach(u, group, outside);
    }
    if (outside || ray(group) != 1) {
      for (const Found& f : group) state[f.v] = kOutside;
      continue;
    }
    // Inside: the whole patch, unless it reaches a vertex known to be outside.
    flood = group;
    for (size_t f = 0; f < flood.size() && !outside; ++f) {
      const Found u = flood[f];
      reach(u, flood, outside);
    }
    for (const Found& f : flood) state[f.v] = outside ? kOutside : kInside;
    if (!outside) out.insert(out.end(), flood.begin(), flood.end());
  }
  // Components without a hit triangle: wholly inside or outside.
  for (size_t c = 0; c + 1 < im.comp_start.size(); ++c) {
    if (comp_hit[c]) continue;
    const uint32_t* first = im.comp_vtx.data() + im.comp_start[c];
    const uint32_t* last = im.comp_vtx.data() + im.comp_start[c + 1];
    if (!in_box(*first)) continue;
    group.clear();
    for (const uint32_t* v = first; v != std::min(last, first + 3); ++v) group.push_back({*v, kNoHint});
    if (ray(group) != 1 || !std::all_of(first, last, in_box)) continue;
    for (const uint32_t* v = first; v != last; ++v) out.push_back({*v, kNoHint});
  }
  return out;
}

/// Column centres along one axis, ascending: c[i] = (base + i + 1/2) h rounded to the grid.
struct Centres {
  std::vector<double> c;
  Centres(long base, size_t n, double h) : c(n), base_(base), h_(h) {
    for (size_t i = 0; i < n; ++i) c[i] = round_to_grid((double(base + long(i)) + 0.5) * h);
  }
  /// The first i with c[i] >= a, c.size() when none.
  size_t lower(double a) const {
    return settle(a, [&](size_t i) { return c[i] >= a; });
  }
  /// The first i with c[i] > b, c.size() when none.
  size_t upper(double b) const {
    return settle(b, [&](size_t i) { return c[i] > b; });
  }

 private:
  long base_;
  double h_;
  /// The first i where pred (false, then true along c) holds: estimated from x, then settled.
  template <class Pred>
  size_t settle(double x, Pred pred) const {
    size_t i = size_t(std::clamp(std::ceil(x / h_ - 0.5 - double(base_)), 0.0, double(c.size())));
    while (i > 0 && pred(i - 1)) --i;
    while (i < c.size() && !pred(i)) ++i;
    return i;
  }
};

/// A triangle that may cross a column (leaf order), with its extent in y.
struct Crosser {
  uint32_t tri;
  double y_lo, y_hi;
};

struct Crossing {
  double z;
  uint32_t column;  ///< rank of its column among the band's marked ones
  int8_t delta;  ///< change of the winding number going up
  uint8_t mesh;
};

/// The best inside vertex so far: larger distance first, then the lower (side, vertex).
struct Deepest {
  double d2 = -1;
  int side = 0;
  uint32_t vertex = 0;
  bool better_than(const Deepest& o) const {
    if (d2 != o.d2) return d2 > o.d2;
    return side != o.side ? side < o.side : vertex < o.vertex;
  }
};

}  // namespace

void compute_figures(const Query& q, const CollisionOptions& options, CollisionResult& r) {
  const Side sa{q.a, &q.a->grid_mm, nullptr};
  const Side sb{q.b, &q.b_grid_mm, &q.m};
  if (q.a->nodes.empty() || q.b->nodes.empty()) return;
  const int workers = std::max(1, q.threads);
  const size_t nta = q.a->mesh->triangles.size(), ntb = q.b->mesh->triangles.size();
  std::vector<uint8_t> hit_a(nta, 0), hit_b(ntb, 0);
  for (const auto& p : r.pairs) hit_a[p.a] = 1, hit_b[p.b] = 1;
  // Each hit triangle with the first triangle of the other that it meets, ascending.
  std::vector<std::pair<uint32_t, uint32_t>> partner_a, partner_b;
  for (const auto& p : r.pairs) {
    if (partner_a.empty() || partner_a.back().first != p.a) partner_a.push_back({p.a, p.b});  // sorted by a
    partner_b.push_back({p.b, p.a});
  }
  std::sort(partner_b.begin(), partner_b.end());
  partner_b.erase(std::unique(partner_b.begin(), partner_b.end(), [](const auto& x, const auto& y) { return x.first == y.first; }),
                  partner_b.end());
  std::vector<Found> in_a, in_b;  // A's vertices inside B, B's inside A
  run_workers(std::min(2, workers), [&](int w) {
    if (w == 0 || workers == 1) in_a = inside_vertices(sa, sb, hit_a, partner_a);
    if (w == 1 || workers == 1) in_b = inside_vertices(sb, sa, hit_b, partner_b);
  });

  // Penetration: the inside vertex farthest from the other surface. A vertex's search stops as
  // soon as it is certainly closer than the deepest so far (then it cannot be the deepest).
  {
    std::vector<std::pair<int, Found>> todo;
    for (int side = 0; side < 2; ++side) {
      // Last found first: a flood ends at the vertices farthest from the curve, often the deepest,
      // whose depth then stops the searches of the others early.
      const auto& in = side == 0 ? in_a : in_b;
      for (auto f = in.rbegin(); f != in.rend(); ++f) todo.push_back({side, *f});
    }
    std::vector<Deepest> best(static_cast<size_t>(workers));
    std::atomic<size_t> next{0};
    run_workers(workers, [&](int w) {
      Deepest& b = best[size_t(w)];
      std::vector<std::pair<double, uint32_t>> heap;
      for (;;) {
        const size_t c = next.fetch_add(64, std::memory_order_relaxed);
        if (c >= todo.size()) break;
        for (size_t k = c; k < std::min(todo.size(), c + 64); ++k) {
          const auto [side, f] = todo[k];
          const Side& self = side == 0 ? sa : sb;
          const Side& other = side == 0 ? sb : sa;
          const Deepest d{nearest2(other, self.v(f.v), std::max(b.d2, 0.0), f.hint, heap), side, f.v};
          if (d.better_than(b)) b = d;
        }
      }
    });
    Deepest deepest;
    for (const Deepest& b : best)
      if (b.better_than(deepest)) deepest = b;
    if (deepest.d2 > 0) {
      r.max_penetration_mm = std::sqrt(deepest.d2);
      const Eigen::Vector3f& o = (deepest.side == 0 ? sa : sb).im->mesh->positions_mm[deepest.vertex];
      if (deepest.side == 0) {
        r.deepest_point_mm = o.cast<double>();
      } else {
        const P3 x = map_point(q.m, P3{o.x(), o.y(), o.z()});
        r.deepest_point_mm = Eigen::Vector3d(x.x, x.y, x.z);
      }
    }
  }

  // Overlap volume. Every column through A and B's common part enters it through a triangle of A
  // inside B or meeting B, or one of B inside A or meeting A ("key" triangles): their footprints
  // decide which columns to integrate, and their box bounds the common part.
  const double h = options.volume_cell_mm;
  double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  std::vector<uint32_t> key[2];  // triangle ids (the mesh's own numbering)
  for (int mi = 0; mi < 2; ++mi) {
    const Side& s = mi == 0 ? sa : sb;
    const auto& hit = mi == 0 ? hit_a : hit_b;
    const auto& in = mi == 0 ? in_a : in_b;
    std::vector<uint8_t> taken(hit.size(), 0);
    auto take = [&](uint32_t t) {
      if (taken[t]) return;
      taken[t] = 1;
      key[mi].push_back(t);
      for (uint32_t i : s.tri(t))
        for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], s.v(i)[k]), hi[k] = std::max(hi[k], s.v(i)[k]);
    };
    const auto& pairs = r.pairs;
    for (const auto& p : pairs) take(mi == 0 ? p.a : p.b);
    const auto& start = s.im->vtx_tri_start;
    for (const Found& f : in)
      for (uint32_t k = start[f.v]; k < start[f.v + 1]; ++k) take(s.im->vtx_tri[k]);
    std::sort(key[mi].begin(), key[mi].end());
  }
  if (key[0].empty() && key[1].empty()) return;
  const long i0 = long(std::floor(lo[0] / h - 0.5)), i1 = long(std::ceil(hi[0] / h - 0.5));
  const long j0 = long(std::floor(lo[1] / h - 0.5)), j1 = long(std::ceil(hi[1] / h - 0.5));
  const size_t ni = size_t(i1 - i0 + 1), nj = size_t(j1 - j0 + 1);
  if (double(ni) * double(nj) > double(kMaxColumns))
    throw ArgumentError(std::string("collide: the overlap region needs more than 2^34 columns of ")
                            .append(std::to_string(h))
                            .append(" mm; use a larger volume_cell_mm"));
  const double z0 = lo[2], z1 = hi[2];
  // Column centres on the grid; column (i, j) at ((i0 + i + 0.5) h, (j0 + j + 0.5) h).
  const Centres ccx(i0, ni, h), ccy(j0, nj, h);
  const std::vector<double>&cx = ccx.c, &cy = ccy.c;
  auto col_range = [](const Centres& c, double a, double b, size_t& first, size_t& last) {
    first = c.lower(a);
    last = c.upper(b);  // exclusive
  };

  // Triangles that can cross a column within [z0, z1] or below it ("below": the winding number
  // counts up from -inf) or within or above it ("above": counts down from +inf): whichever set is
  // smaller.
  std::vector<Crosser> crossers[2];
  bool above[2] = {false, false};
  run_workers(std::min(2, workers), [&](int w) {
    for (int mi = 0; mi < 2; ++mi) {
      if (workers > 1 && mi != w) continue;
      const Side& s = mi == 0 ? sa : sb;
      // The two descents run in lockstep and the first to finish (the smaller set, nearly
      // always) is taken.
      std::vector<Crosser> set[2];
      std::vector<uint32_t> stack[2] = {{0}, {0}};
      int done = -1;
      while (done < 0) {
        for (int d = 0; d < 2 && done < 0; ++d) {  // d = 0: below, 1: above
          if (stack[d].empty()) {
            done = d;
            break;
          }
          const uint32_t n = stack[d].back();
          stack[d].pop_back();
          double c[3], e[3];
          s.box(n, c, e);
          if (c[0] + e[0] < lo[0] || c[0] - e[0] > hi[0] || c[1] + e[1] < lo[1] || c[1] - e[1] > hi[1]) continue;
          if (d == 0 ? c[2] - e[2] > z1 : c[2] + e[2] < z0) continue;
          const Node& nd = s.im->nodes[n];
          if (nd.count == 0) {
            stack[d].push_back(nd.index);
            stack[d].push_back(n + 1);
            continue;
          }
          for (uint32_t k = 0; k < nd.count; ++k) {
            const auto& v = s.im->leaf_vtx[nd.index + k];
            const P3 &a = s.v(v[0]), &b = s.v(v[1]), &cc = s.v(v[2]);
            if (std::max({a.x, b.x, cc.x}) < lo[0] || std::min({a.x, b.x, cc.x}) > hi[0] ||
                std::max({a.y, b.y, cc.y}) < lo[1] || std::min({a.y, b.y, cc.y}) > hi[1])
              continue;
            if (d == 0 ? std::min({a.z, b.z, cc.z}) <= z1 : std::max({a.z, b.z, cc.z}) >= z0)
              set[d].push_back({nd.index + k, std::min({a.y, b.y, cc.y}), std::max({a.y, b.y, cc.y})});
          }
        }
      }
      above[mi] = done == 1;
      crossers[mi] = std::move(set[done]);
    }
  });

  const double inv_h = 1.0 / h;
  // Bands of rows, each integrated on its own (bounded memory; the bands run in parallel).
  const size_t band_rows = std::max<size_t>(1, std::min(nj, kBandColumns / ni));
  const size_t bands = (nj + band_rows - 1) / band_rows;
  struct Item {
    uint32_t tri;
    uint8_t mesh;
  };
  std::vector<std::vector<Item>> band_key(bands), band_cross(bands);
  auto bucket = [&](double y_lo, double y_hi, uint32_t t, uint8_t mi, std::vector<std::vector<Item>>& into) {
    size_t ja, jb;
    col_range(ccy, y_lo, y_hi, ja, jb);
    if (ja >= jb) return;
    for (size_t b = ja / band_rows; b <= (jb - 1) / band_rows; ++b) into[b].push_back({t, mi});
  };
  for (uint8_t mi = 0; mi < 2; ++mi) {
    const Side& s = mi == 0 ? sa : sb;
    for (uint32_t t : key[mi]) {
      const auto& v = s.tri(t);
      bucket(std::min({s.v(v[0]).y, s.v(v[1]).y, s.v(v[2]).y}), std::max({s.v(v[0]).y, s.v(v[1]).y, s.v(v[2]).y}), t, mi, band_key);
    }
    for (const Crosser& c : crossers[mi]) bucket(c.y_lo, c.y_hi, c.tri, mi, band_cross);
  }
  std::vector<double> band_length(bands, 0.0);
  std::atomic<size_t> next_band{0};
  run_workers(workers, [&](int) {
    std::vector<uint32_t> marked;
    std::vector<Crossing> crossings, sorted;
    std::vector<uint32_t> start, sat;
    for (;;) {
      const size_t band = next_band.fetch_add(1, std::memory_order_relaxed);
      if (band >= bands) break;
      const size_t r0 = band * band_rows, r1 = std::min(nj, r0 + band_rows), nr = r1 - r0;
      marked.assign(ni * nr, 0);
      for (const Item& it : band_key[band]) {
        const Side& s = it.mesh == 0 ? sa : sb;
        const auto& v = s.tri(it.tri);
        const P3 &a = s.v(v[0]), &b = s.v(v[1]), &c = s.v(v[2]);
        size_t ia, ib, ja, jb;
        col_range(ccx, std::min({a.x, b.x, c.x}), std::max({a.x, b.x, c.x}), ia, ib);
        col_range(ccy, std::min({a.y, b.y, c.y}), std::max({a.y, b.y, c.y}), ja, jb);
        for (size_t j = std::max(ja, r0); j < std::min(jb, r1); ++j)
          for (size_t i = ia; i < ib; ++i) marked[(j - r0) * ni + i] = 1;
      }
      crossings.clear();
      // Marked columns counted over each rectangle from the band's corner: a triangle over none
      // is skipped at once.
      // Each marked column gets its rank in the band (slot = rank + 1; 0: not marked).
      sat.assign((ni + 1) * (nr + 1), 0);
      uint32_t marked_count = 0;
      for (size_t j = 0; j < nr; ++j) {
        uint32_t row = 0;
        for (size_t i = 0; i < ni; ++i) {
          uint32_t& m = marked[j * ni + i];
          row += m;
          if (m) m = ++marked_count;
          sat[(j + 1) * (ni + 1) + i + 1] = sat[j * (ni + 1) + i + 1] + row;
        }
      }
      for (const Item& it : band_cross[band]) {
        const Side& s = it.mesh == 0 ? sa : sb;
        const auto& v = s.im->leaf_vtx[it.tri];
        const P3* p[3] = {&s.v(v[0]), &s.v(v[1]), &s.v(v[2])};
        size_t ia, ib, ja, jb;
        col_range(ccx, std::min({p[0]->x, p[1]->x, p[2]->x}), std::max({p[0]->x, p[1]->x, p[2]->x}), ia, ib);
        col_range(ccy, std::min({p[0]->y, p[1]->y, p[2]->y}), std::max({p[0]->y, p[1]->y, p[2]->y}), ja, jb);
        ja = std::max(ja, r0), jb = std::min(jb, r1);
        if (ia >= ib || ja >= jb) continue;
        if (sat[(jb - r0) * (ni + 1) + ib] + sat[(ja - r0) * (ni + 1) + ia] ==
            sat[(ja - r0) * (ni + 1) + ib] + sat[(jb - r0) * (ni + 1) + ia])
          continue;  // no marked column under it
        const int orient = orient2d(p[0]->x, p[0]->y, p[1]->x, p[1]->y, p[2]->x, p[2]->y);
        if (orient == 0) continue;  // vertical: a perturbed column never crosses it
        const double ux = p[1]->x - p[0]->x, uy = p[1]->y - p[0]->y, uz = p[1]->z - p[0]->z;
        const double wx = p[2]->x - p[0]->x, wy = p[2]->y - p[0]->y, wz = p[2]->z - p[0]->z;
        const double nx = uy * wz - uz * wy, ny = uz * wx - ux * wz, nz = ux * wy - uy * wx;
        const double zmin = std::min({p[0]->z, p[1]->z, p[2]->z}), zmax = std::max({p[0]->z, p[1]->z, p[2]->z});
        double dx_dy[3];  // of each edge, for the estimates
        for (int k = 0; k < 3; ++k) {
          const P3 &s0 = *p[k], &s1 = *p[(k + 1) % 3];
          dx_dy[k] = s0.y != s1.y ? (s1.x - s0.x) / (s1.y - s0.y) : 0.0;
        }
        for (size_t j = ja; j < jb; ++j) {
          // The columns of row j inside the projected triangle, ties broken as if the column moved
          // by (e, e^2): every column then crosses a closed surface an even number of times. Along
          // the row an edge's orientation is linear in x, so its side is a step: the triangle
          // covers one run of columns, and each step is placed by exact tests near its estimate.
          size_t first = ia, end = ib;
          for (int k = 0; k < 3 && first < end; ++k) {
            const P3& s0 = *p[k];
            const P3& s1 = *p[(k + 1) % 3];
            auto side = [&](size_t i) {
              const int o = orient2d(s0.x, s0.y, s1.x, s1.y, cx[i], cy[j]);
              return o != 0 ? o : s1.y != s0.y ? (s0.y > s1.y ? 1 : -1) : (s1.x > s0.x ? 1 : -1);
            };
            if (s0.y == s1.y) {  // along the row: one side for the whole row
              if (side(first) != orient) end = first;
              continue;
            }
            const int right = s0.y > s1.y ? 1 : -1;  // the side at and right of the step
            const double x_edge = s0.x + dx_dy[k] * (cy[j] - s0.y);
            size_t g = size_t(std::clamp(std::ceil(x_edge * inv_h - 0.5) - double(i0), double(first), double(end)));
            while (g > first && side(g - 1) == right) --g;
            while (g < end && side(g) != right) ++g;
            if (right == orient)
              first = g;
            else
              end = g;
          }
          for (size_t i = first; i < end; ++i) {
            const uint32_t slot = marked[(j - r0) * ni + i];
            if (!slot) continue;
            const double z = std::clamp(p[0]->z - (nx * (cx[i] - p[0]->x) + ny * (cy[j] - p[0]->y)) / nz, zmin, zmax);
            crossings.push_back({z, slot - 1, int8_t(orient > 0 ? -1 : 1), it.mesh});
          }
        }
      }
      // Group by marked column (counting sort), then sweep each column upwards.
      const size_t ncol = marked_count;
      start.assign(ncol + 1, 0);
      for (const auto& c : crossings) ++start[c.column + 1];
      for (size_t k = 0; k < ncol; ++k) start[k + 1] += start[k];
      sorted.resize(crossings.size());
      for (const auto& c : crossings) sorted[start[c.column]++] = c;  // start[k] becomes the end of k
      double length = 0;
      uint32_t b = 0;
      for (size_t col = 0; col < ncol; ++col) {
        const uint32_t e = start[col];
        if (e - b > 1) {
          // By height, then mesh (a column holds a few crossings: insertion sort).
          for (uint32_t k = b + 1; k < e; ++k) {
            const Crossing c = sorted[k];
            uint32_t m = k;
            for (; m > b && (sorted[m - 1].z > c.z || (sorted[m - 1].z == c.z && sorted[m - 1].mesh > c.mesh)); --m)
              sorted[m] = sorted[m - 1];
            sorted[m] = c;
          }
          int w[2] = {0, 0};
          for (uint32_t k = b; k < e; ++k)
            if (above[sorted[k].mesh]) w[sorted[k].mesh] -= sorted[k].delta;
          for (uint32_t k = b; k < e; ++k) {
            w[sorted[k].mesh] += sorted[k].delta;
            if (k + 1 < e && w[0] > 0 && w[1] > 0) {
              const double za = std::max(sorted[k].z, z0), zb = std::min(sorted[k + 1].z, z1);
              if (zb > za) length += zb - za;
            }
          }
        }
        b = e;
      }
      band_length[band] = length;
    }
  });
  double length_sum = 0;
  for (double l : band_length) length_sum += l;
  r.overlap_volume_mm3 = length_sum * h * h;
}

}  // namespace og::col
