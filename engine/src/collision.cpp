// Collision between two rigid meshes: the hierarchy (binned-SAH AABB tree in each mesh's own
// frame), the dual descent with B's boxes mapped into A's frame, the exact leaf tests, the
// segments and their polylines. Predicates and constructions: collision_predicates.cpp; depth and
// overlap volume: collision_figures.cpp.
#include "engine/collision.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <functional>
#include <mutex>
#include <numeric>
#include <string>
#include <thread>
#include <tuple>

#include "collision_internal.h"
#include "engine/error.h"
#include "engine/parallel.h"

namespace og {
namespace col {
namespace {

constexpr uint32_t kLeafSize = 4;
constexpr int kBins = 16;
/// Slack on every node box test (mm): covers rounding the vertices to the grid (2^-21 per
/// coordinate, on both sides) and the double error of mapping B's boxes (< 1e-10 mm at 1e5 mm).
constexpr double kBoxMargin_mm = 1e-5;

struct Box {
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  void grow(const float* p) {
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
  }
  void grow(const Box& b) {
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], b.lo[k]), hi[k] = std::max(hi[k], b.hi[k]);
  }
  double half_area() const {
    const double dx = double(hi[0]) - lo[0], dy = double(hi[1]) - lo[1], dz = double(hi[2]) - lo[2];
    return dx * dy + dy * dz + dz * dx;
  }
};

struct Builder {
  std::vector<Box> tri_box;
  std::vector<std::array<float, 3>> centroid;
  std::vector<uint32_t> order;
  std::vector<Node> nodes;

  uint32_t build(uint32_t begin, uint32_t end) {
    const uint32_t id = uint32_t(nodes.size());
    nodes.push_back({});
    Box box, cbox;
    for (uint32_t i = begin; i < end; ++i) {
      box.grow(tri_box[order[i]]);
      cbox.grow(centroid[order[i]].data());
    }
    for (int k = 0; k < 3; ++k) nodes[id].lo[k] = box.lo[k], nodes[id].hi[k] = box.hi[k];
    const uint32_t n = end - begin;
    if (n <= kLeafSize) {
      nodes[id].index = begin;
      nodes[id].count = n;
      return id;
    }
    // Binned SAH over the three axes.
    int best_axis = -1, best_split = 0;
    double best_cost = INFINITY;
    for (int k = 0; k < 3; ++k) {
      const double lo = cbox.lo[k], ext = double(cbox.hi[k]) - lo;
      if (!(ext > 0)) continue;
      Box bins[kBins];
      uint32_t counts[kBins] = {};
      const double scale = kBins / ext;
      for (uint32_t i = begin; i < end; ++i) {
        const int b = std::min(kBins - 1, int((centroid[order[i]][k] - lo) * scale));
        bins[b].grow(tri_box[order[i]]);
        ++counts[b];
      }
      Box right[kBins];
      uint32_t right_n[kBins] = {};
      Box acc;
      uint32_t acc_n = 0;
      for (int b = kBins - 1; b > 0; --b) {
        acc.grow(bins[b]);
        acc_n += counts[b];
        right[b] = acc;
        right_n[b] = acc_n;
      }
      Box left;
      uint32_t left_n = 0;
      for (int b = 1; b < kBins; ++b) {
        left.grow(bins[b - 1]);
        left_n += counts[b - 1];
        if (left_n == 0 || right_n[b] == 0) continue;
        const double cost = left.half_area() * left_n + right[b].half_area() * right_n[b];
        if (cost < best_cost) best_cost = cost, best_axis = k, best_split = b;
      }
    }
    uint32_t mid;
    if (best_axis < 0) {
      mid = begin + n / 2;  // all centroids equal: split by count
    } else {
      const double lo = cbox.lo[best_axis], scale = kBins / (double(cbox.hi[best_axis]) - lo);
      const auto it = std::partition(order.begin() + begin, order.begin() + end, [&](uint32_t t) {
        return std::min(kBins - 1, int((centroid[t][best_axis] - lo) * scale)) < best_split;
      });
      mid = uint32_t(it - order.begin());
      if (mid == begin || mid == end) mid = begin + n / 2;
    }
    build(begin, mid);
    const uint32_t right = build(mid, end);
    nodes[id].index = right;
    nodes[id].count = 0;
    return id;
  }
};

inline bool finite_and_bounded(double x) { return std::isfinite(x) && std::fabs(x) <= kCollisionMaxCoordinate_mm; }

/// A B node's box mapped into A's frame: centre and half extents (double).
struct MappedBox {
  double c[3], e[3];
};

inline MappedBox map_box(const Motion& m, const Node& n) {
  MappedBox out;
  double c[3], e[3];
  for (int k = 0; k < 3; ++k) c[k] = 0.5 * (double(n.lo[k]) + n.hi[k]), e[k] = 0.5 * (double(n.hi[k]) - n.lo[k]);
  for (int i = 0; i < 3; ++i) {
    out.c[i] = m.r[i][0] * c[0] + m.r[i][1] * c[1] + m.r[i][2] * c[2] + m.t[i];
    out.e[i] = std::fabs(m.r[i][0]) * e[0] + std::fabs(m.r[i][1]) * e[1] + std::fabs(m.r[i][2]) * e[2] + kBoxMargin_mm;
  }
  return out;
}

inline bool overlaps(const Node& a, const MappedBox& b) {
  for (int k = 0; k < 3; ++k) {
    if (double(a.lo[k]) > b.c[k] + b.e[k]) return false;
    if (double(a.hi[k]) < b.c[k] - b.e[k]) return false;
  }
  return true;
}

inline double node_size(const Node& n) {
  return std::max({double(n.hi[0]) - n.lo[0], double(n.hi[1]) - n.lo[1], double(n.hi[2]) - n.lo[2]});
}
inline double mapped_size(const MappedBox& b) { return 2 * std::max({b.e[0], b.e[1], b.e[2]}); }

struct TriBox {
  double lo[3], hi[3];
};
inline TriBox tri_box(const P3& a, const P3& b, const P3& c) {
  return {{std::min({a.x, b.x, c.x}), std::min({a.y, b.y, c.y}), std::min({a.z, b.z, c.z})},
          {std::max({a.x, b.x, c.x}), std::max({a.y, b.y, c.y}), std::max({a.z, b.z, c.z})}};
}
inline bool boxes_touch(const TriBox& a, const TriBox& b) {
  return a.lo[0] <= b.hi[0] && b.lo[0] <= a.hi[0] && a.lo[1] <= b.hi[1] && b.lo[1] <= a.hi[1] &&
         a.lo[2] <= b.hi[2] && b.lo[2] <= a.hi[2];
}
inline bool box_touches_mapped(const TriBox& a, const MappedBox& b) {
  for (int k = 0; k < 3; ++k)
    if (a.lo[k] > b.c[k] + b.e[k] || a.hi[k] < b.c[k] - b.e[k]) return false;
  return true;
}

/// What one worker finds.
struct Found {
  std::vector<TrianglePair> pairs;
  std::vector<IntersectionSegment> segments;
  std::vector<std::array<P3, 2>> scratch;
};

struct Task {
  uint32_t a, b;
  MappedBox bb;
};

/// The exact tests of one leaf pair.
void leaf_pair(const Query& q, const Node& na, const Node& nb, const MappedBox& bb, bool segments, Found& f) {
  const auto& A = *q.a;
  const auto& B = *q.b;
  TriBox ub[kLeafSize];
  TriPlane up[kLeafSize];
  const P3* uv[kLeafSize][3];
  bool up_ready[kLeafSize] = {};
  const uint32_t nbc = nb.count;
  for (uint32_t j = 0; j < nbc; ++j) {
    const auto& v = B.leaf_vtx[nb.index + j];
    for (int k = 0; k < 3; ++k) uv[j][k] = &q.b_grid_mm[v[k]];
    ub[j] = tri_box(*uv[j][0], *uv[j][1], *uv[j][2]);
  }
  for (uint32_t i = 0; i < na.count; ++i) {
    const auto& v = A.leaf_vtx[na.index + i];
    const P3* tv[3] = {&A.grid_mm[v[0]], &A.grid_mm[v[1]], &A.grid_mm[v[2]]};
    const TriBox tb = tri_box(*tv[0], *tv[1], *tv[2]);
    if (!box_touches_mapped(tb, bb)) continue;
    bool tp_ready = false;
    TriPlane tp;
    for (uint32_t j = 0; j < nbc; ++j) {
      if (!boxes_touch(tb, ub[j])) continue;
      if (!tp_ready) tp.set(*tv[0], *tv[1], *tv[2]), tp_ready = true;
      // Plane-side rejection: B's triangle strictly on one side of A's plane.
      double det;
      const int s0 = tp.side(*uv[j][0], det), s1 = tp.side(*uv[j][1], det), s2 = tp.side(*uv[j][2], det);
      if ((s0 > 0 && s1 > 0 && s2 > 0) || (s0 < 0 && s1 < 0 && s2 < 0)) continue;
      if (!up_ready[j]) up[j].set(*uv[j][0], *uv[j][1], *uv[j][2]), up_ready[j] = true;
      if (!tri_tri_intersect(tv, uv[j], tp, up[j])) continue;
      const TrianglePair p{A.leaf_tri[na.index + i], B.leaf_tri[nb.index + j]};
      f.pairs.push_back(p);
      if (segments) {
        f.scratch.clear();
        const bool coplanar = tri_tri_construct(tv, uv[j], f.scratch);
        for (const auto& s : f.scratch)
          f.segments.push_back({Eigen::Vector3d(s[0].x, s[0].y, s[0].z), Eigen::Vector3d(s[1].x, s[1].y, s[1].z), p.a, p.b, coplanar});
      }
    }
  }
}

/// Depth-first dual descent from one task.
void descend(const Query& q, Task root, bool segments, Found& f, std::vector<Task>& stack) {
  const auto& an = q.a->nodes;
  const auto& bn = q.b->nodes;
  stack.clear();
  stack.push_back(root);
  while (!stack.empty()) {
    const Task t = stack.back();
    stack.pop_back();
    const Node& na = an[t.a];
    const Node& nb = bn[t.b];
    const bool a_leaf = na.count != 0, b_leaf = nb.count != 0;
    if (a_leaf && b_leaf) {
      leaf_pair(q, na, nb, t.bb, segments, f);
      continue;
    }
    if (b_leaf || (!a_leaf && node_size(na) >= mapped_size(t.bb))) {
      const uint32_t c0 = t.a + 1, c1 = na.index;
      if (overlaps(an[c1], t.bb)) stack.push_back({c1, t.b, t.bb});
      if (overlaps(an[c0], t.bb)) stack.push_back({c0, t.b, t.bb});
    } else {
      const uint32_t c0 = t.b + 1, c1 = nb.index;
      const MappedBox b0 = map_box(q.m, bn[c0]), b1 = map_box(q.m, bn[c1]);
      if (overlaps(na, b1)) stack.push_back({t.a, c1, b1});
      if (overlaps(na, b0)) stack.push_back({t.a, c0, b0});
    }
  }
}

/// Splits the descent into independent tasks (breadth first) for the threads.
std::vector<Task> make_tasks(const Query& q, size_t want) {
  std::vector<Task> tasks;
  const MappedBox root_b = map_box(q.m, q.b->nodes[0]);
  if (!overlaps(q.a->nodes[0], root_b)) return tasks;
  tasks.push_back({0, 0, root_b});
  const auto& an = q.a->nodes;
  const auto& bn = q.b->nodes;
  for (int round = 0; round < 24 && tasks.size() < want; ++round) {
    std::vector<Task> next;
    bool split_any = false;
    for (const Task& t : tasks) {
      const Node& na = an[t.a];
      const Node& nb = bn[t.b];
      const bool a_leaf = na.count != 0, b_leaf = nb.count != 0;
      if (a_leaf && b_leaf) {
        next.push_back(t);
        continue;
      }
      split_any = true;
      if (b_leaf || (!a_leaf && node_size(na) >= mapped_size(t.bb))) {
        for (uint32_t c : {t.a + 1, na.index})
          if (overlaps(an[c], t.bb)) next.push_back({c, t.b, t.bb});
      } else {
        for (uint32_t c : {t.b + 1, nb.index}) {
          const MappedBox bb = map_box(q.m, bn[c]);
          if (overlaps(na, bb)) next.push_back({t.a, c, bb});
        }
      }
    }
    tasks.swap(next);
    if (!split_any) break;
  }
  return tasks;
}

// ---- polylines ----

/// Welds segment endpoints (exactly equal first, then within kWeld_mm) and chains the segments
/// into polylines; repeated segments (same two welded ends, e.g. shared by the two triangles along
/// an edge) count once. Returns the total length.
double chain_polylines(const std::vector<IntersectionSegment>& segs, std::vector<std::vector<Eigen::Vector3d>>& lines) {
  constexpr double kWeld_mm = 1e-9;
  const size_t n = segs.size();
  std::vector<Eigen::Vector3d> pts(2 * n);
  for (size_t i = 0; i < n; ++i) pts[2 * i] = segs[i].p0_mm, pts[2 * i + 1] = segs[i].p1_mm;
  std::vector<uint32_t> parent(pts.size());
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  // Points within kWeld_mm of each other fall in one run of gaps <= kWeld_mm along x, then along y
  // within it, then along z: refine the runs axis by axis and compare the few points left.
  std::vector<uint32_t> ids(pts.size());
  std::iota(ids.begin(), ids.end(), 0u);
  std::vector<std::tuple<size_t, size_t, int>> work{{0, ids.size(), 0}};
  while (!work.empty()) {
    const auto [b, e, axis] = work.back();
    work.pop_back();
    if (e - b <= 8 || axis == 3) {
      for (size_t s0 = b; s0 < e; ++s0)
        for (size_t s1 = s0 + 1; s1 < e; ++s1)
          if ((pts[ids[s0]] - pts[ids[s1]]).squaredNorm() <= kWeld_mm * kWeld_mm) {
            const uint32_t x = find(ids[s0]), y = find(ids[s1]);
            if (x != y) parent[std::max(x, y)] = std::min(x, y);
          }
      continue;
    }
    std::sort(ids.begin() + long(b), ids.begin() + long(e), [&, ax = axis](uint32_t i, uint32_t j) {  // clang < 16: no capture of a binding
      return pts[i][ax] != pts[j][ax] ? pts[i][ax] < pts[j][ax] : i < j;
    });
    size_t run = b;
    for (size_t k = b + 1; k <= e; ++k)
      if (k == e || pts[ids[k]][axis] - pts[ids[k - 1]][axis] > kWeld_mm) {
        if (k - run > 1) work.push_back({run, k, axis + 1});
        run = k;
      }
  }
  // Vertex ids: roots in order of first appearance.
  std::vector<uint32_t> vid(pts.size(), UINT32_MAX);
  std::vector<Eigen::Vector3d> verts;
  std::vector<uint32_t> root_vid(pts.size(), UINT32_MAX);
  for (size_t i = 0; i < pts.size(); ++i) {
    const uint32_t r = find(uint32_t(i));
    if (root_vid[r] == UINT32_MAX) root_vid[r] = uint32_t(verts.size()), verts.push_back(pts[r]);
    vid[i] = root_vid[r];
  }
  // Unique edges; zero-length ones are kept only as isolated points. Where faces touch face to face
  // (coplanar pairs), each overlap polygon gives its edges: an edge inside the contact area comes
  // from the polygons on both sides of it (an even number of times) and is dropped, so that only
  // the contact area's outline remains; an edge any crossing pair gives is kept.
  std::vector<std::pair<uint32_t, uint32_t>> edges;
  std::vector<uint8_t> edge_coplanar;
  std::vector<uint8_t> used_vertex(verts.size(), 0);
  for (size_t i = 0; i < n; ++i) {
    uint32_t a = vid[2 * i], b = vid[2 * i + 1];
    if (a == b) continue;
    if (a > b) std::swap(a, b);
    edges.push_back({a, b});
    edge_coplanar.push_back(segs[i].coplanar ? 1 : 0);
  }
  std::vector<std::pair<uint32_t, uint32_t>> sorted_edges = edges;
  std::sort(sorted_edges.begin(), sorted_edges.end());
  sorted_edges.erase(std::unique(sorted_edges.begin(), sorted_edges.end()), sorted_edges.end());
  std::vector<uint32_t> coplanar_count(sorted_edges.size(), 0);
  std::vector<uint8_t> crossing(sorted_edges.size(), 0);
  auto slot = [&](const std::pair<uint32_t, uint32_t>& e) {
    return size_t(std::lower_bound(sorted_edges.begin(), sorted_edges.end(), e) - sorted_edges.begin());
  };
  for (size_t i = 0; i < edges.size(); ++i) {
    if (edge_coplanar[i]) ++coplanar_count[slot(edges[i])];
    else crossing[slot(edges[i])] = 1;
  }
  // Keep the first-appearance order of edges (deterministic, follows the sorted pairs).
  {
    std::vector<uint8_t> taken(sorted_edges.size(), 0);
    std::vector<std::pair<uint32_t, uint32_t>> uniq;
    for (const auto& e : edges) {
      const size_t k = slot(e);
      if (taken[k]) continue;
      taken[k] = 1;
      if (crossing[k] || coplanar_count[k] % 2 == 1) uniq.push_back(e);
    }
    edges.swap(uniq);
  }
  const size_t nv = verts.size(), ne = edges.size();
  std::vector<uint32_t> deg(nv + 1, 0), adj(2 * ne);
  for (const auto& e : edges) ++deg[e.first + 1], ++deg[e.second + 1];
  for (size_t v = 0; v < nv; ++v) deg[v + 1] += deg[v];
  {
    std::vector<uint32_t> fill(deg.begin(), deg.end() - 1);
    for (size_t i = 0; i < ne; ++i) adj[fill[edges[i].first]++] = uint32_t(i), adj[fill[edges[i].second]++] = uint32_t(i);
  }
  std::vector<uint8_t> edge_used(ne, 0);
  double length = 0;
  auto walk = [&](uint32_t start, uint32_t first_edge) {
    std::vector<Eigen::Vector3d> line{verts[start]};
    uint32_t v = start, e = first_edge;
    for (;;) {
      edge_used[e] = 1;
      const uint32_t w = edges[e].first == v ? edges[e].second : edges[e].first;
      length += (verts[w] - verts[v]).norm();
      line.push_back(verts[w]);
      used_vertex[v] = used_vertex[w] = 1;
      v = w;
      if (deg[v + 1] - deg[v] != 2) break;  // an end or a junction
      uint32_t next = UINT32_MAX;
      for (uint32_t k = deg[v]; k < deg[v + 1]; ++k)
        if (!edge_used[adj[k]]) next = adj[k];
      if (next == UINT32_MAX) break;  // closed the loop
      e = next;
    }
    lines.push_back(std::move(line));
  };
  // Open chains start at vertices of degree != 2, then the remaining closed loops.
  for (size_t i = 0; i < ne; ++i) {
    if (edge_used[i]) continue;
    for (uint32_t v : {edges[i].first, edges[i].second}) {
      if (deg[v + 1] - deg[v] == 2) continue;
      for (uint32_t k = deg[v]; k < deg[v + 1]; ++k)
        if (!edge_used[adj[k]]) walk(v, adj[k]);
    }
  }
  for (size_t i = 0; i < ne; ++i)
    if (!edge_used[i]) walk(edges[i].first, uint32_t(i));
  // Point contacts that touch no segment.
  for (size_t i = 0; i < n; ++i)
    if (vid[2 * i] == vid[2 * i + 1] && !used_vertex[vid[2 * i]]) {
      used_vertex[vid[2 * i]] = 1;
      lines.push_back({verts[vid[2 * i]]});
    }
  return length;
}

/// A small persistent pool: the query's parallel sections run on it instead of spawning threads.
class Pool {
 public:
  static Pool& instance() {
    static Pool pool;
    return pool;
  }
  /// Runs fn(worker) for worker in [0, n) (the caller is worker 0). One job at a time: a caller
  /// that finds the pool busy runs every share itself, one after the other.
  void run(int n, const std::function<void(int)>& fn) {
    if (n <= 1) {
      fn(0);
      return;
    }
    std::unique_lock<std::mutex> job_lock(job_mutex_, std::try_to_lock);
    if (!job_lock.owns_lock()) {  // another query holds the pool: run the shares here, in turn
      for (int w = 0; w < n; ++w) fn(w);
      return;
    }
    ensure(n - 1);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      fn_ = &fn;
      active_ = n - 1;
      pending_ = n - 1;
      ++generation_;
      error_ = nullptr;
    }
    cv_.notify_all();
    std::exception_ptr mine;
    try {
      fn(0);
    } catch (...) {
      mine = std::current_exception();
    }
    std::unique_lock<std::mutex> lock(mutex_);
    done_cv_.wait(lock, [&] { return pending_ == 0; });
    fn_ = nullptr;
    if (mine) std::rethrow_exception(mine);
    if (error_) std::rethrow_exception(error_);
  }
  ~Pool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    for (auto& t : threads_) t.join();
  }

 private:
  void ensure(int workers) {
    while (int(threads_.size()) < workers) {
      const int id = int(threads_.size()) + 1;
      threads_.emplace_back([this, id] { loop(id); });
    }
  }
  void loop(int id) {
    uint64_t seen = 0;
    for (;;) {
      const std::function<void(int)>* fn;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [&] { return stop_ || (generation_ != seen && id <= active_); });
        if (stop_) return;
        seen = generation_;
        fn = fn_;
      }
      std::exception_ptr err;
      try {
        (*fn)(id);
      } catch (...) {
        err = std::current_exception();
      }
      std::lock_guard<std::mutex> lock(mutex_);
      if (err && !error_) error_ = err;
      if (--pending_ == 0) done_cv_.notify_all();
    }
  }
  std::mutex job_mutex_, mutex_;
  std::condition_variable cv_, done_cv_;
  std::vector<std::thread> threads_;
  const std::function<void(int)>* fn_ = nullptr;
  int active_ = 0, pending_ = 0;
  uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
};

}  // namespace

void run_workers(int n, const std::function<void(int)>& fn) { Pool::instance().run(n, fn); }

Motion make_motion(const Eigen::Isometry3d& T_a_b) {
  const Eigen::Matrix3d R = T_a_b.linear();
  const Eigen::Vector3d t = T_a_b.translation();
  if (!R.allFinite() || !t.allFinite()) throw ArgumentError("collide: T_a_b is not finite");
  const double err = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (err > 1e-6 || R.determinant() <= 0)
    throw ArgumentError(std::string("collide: T_a_b is not a rigid transform (|R^T R - I| = ")
                            .append(std::to_string(err))
                            .append(", det R = ")
                            .append(std::to_string(R.determinant()))
                            .append(")"));
  Motion m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m.r[i][j] = R(i, j);
    m.t[i] = t[i];
  }
  return m;
}

__attribute__((noinline)) P3 map_point(const Motion& m, const P3& p) {
  return {m.r[0][0] * p.x + m.r[0][1] * p.y + m.r[0][2] * p.z + m.t[0],
          m.r[1][0] * p.x + m.r[1][1] * p.y + m.r[1][2] * p.z + m.t[1],
          m.r[2][0] * p.x + m.r[2][1] * p.y + m.r[2][2] * p.z + m.t[2]};
}

__attribute__((noinline)) void map_and_round(const Motion& m, const Eigen::Vector3f* src, size_t begin, size_t end, P3* dst) {
  bool ok = true;
  for (size_t i = begin; i < end; ++i) {
    const double x = src[i].x(), y = src[i].y(), z = src[i].z();
    const double px = m.r[0][0] * x + m.r[0][1] * y + m.r[0][2] * z + m.t[0];
    const double py = m.r[1][0] * x + m.r[1][1] * y + m.r[1][2] * z + m.t[1];
    const double pz = m.r[2][0] * x + m.r[2][1] * y + m.r[2][2] * z + m.t[2];
    ok &= finite_and_bounded(px) & finite_and_bounded(py) & finite_and_bounded(pz);
    dst[i] = {round_to_grid(px), round_to_grid(py), round_to_grid(pz)};
  }
  if (!ok)
    throw ArgumentError(std::string("collide: T_a_b takes a vertex of B beyond ")
                            .append(std::to_string(kCollisionMaxCoordinate_mm))
                            .append(" mm (or to a non-finite position)"));
}

}  // namespace col

namespace {

void validate_mesh(const Mesh& mesh, const char* what) {
  for (const auto& p : mesh.positions_mm)
    if (!col::finite_and_bounded(p.x()) || !col::finite_and_bounded(p.y()) || !col::finite_and_bounded(p.z()))
      throw ArgumentError(std::string(what).append(": a vertex is not finite or beyond ")
                              .append(std::to_string(kCollisionMaxCoordinate_mm))
                              .append(" mm"));
  const size_t nv = mesh.positions_mm.size();
  for (const auto& t : mesh.triangles)
    if (t[0] >= nv || t[1] >= nv || t[2] >= nv)
      throw ArgumentError(std::string(what).append(": a triangle refers to a vertex that does not exist"));
}

std::vector<col::P3> round_own(const Mesh& mesh) {
  std::vector<col::P3> g(mesh.positions_mm.size());
  for (size_t i = 0; i < g.size(); ++i) {
    const auto& p = mesh.positions_mm[i];
    g[i] = {col::round_to_grid(p.x()), col::round_to_grid(p.y()), col::round_to_grid(p.z())};
  }
  return g;
}

}  // namespace

CollisionMesh::CollisionMesh(std::shared_ptr<const Mesh> mesh) : impl_(std::make_unique<Impl>()) {
  if (!mesh) throw ArgumentError("CollisionMesh: no mesh");
  validate_mesh(*mesh, "CollisionMesh");
  if (mesh->triangles.size() >= UINT32_MAX / 2) throw ArgumentError("CollisionMesh: too many triangles");
  Impl& im = *impl_;
  im.mesh = std::move(mesh);
  const Mesh& m = *im.mesh;
  im.grid_mm = round_own(m);
  const size_t nt = m.triangles.size();
  if (nt > 0) {
    col::Builder b;
    b.tri_box.resize(nt);
    b.centroid.resize(nt);
    b.order.resize(nt);
    for (size_t i = 0; i < nt; ++i) {
      col::Box box;
      for (int k = 0; k < 3; ++k) box.grow(m.positions_mm[m.triangles[i][size_t(k)]].data());
      b.tri_box[i] = box;
      for (int k = 0; k < 3; ++k) b.centroid[i][size_t(k)] = 0.5f * (box.lo[k] + box.hi[k]);
      b.order[i] = uint32_t(i);
    }
    b.nodes.reserve(2 * nt / col::kLeafSize + 2);
    b.build(0, uint32_t(nt));
    im.nodes = std::move(b.nodes);
    im.leaf_tri = std::move(b.order);
    im.leaf_vtx.resize(nt);
    for (size_t i = 0; i < nt; ++i) im.leaf_vtx[i] = m.triangles[im.leaf_tri[i]];
  }
  // vertex -> triangles
  const size_t nv = m.positions_mm.size();
  im.vtx_tri_start.assign(nv + 1, 0);
  for (const auto& t : m.triangles)
    for (uint32_t v : t) ++im.vtx_tri_start[v + 1];
  for (size_t v = 0; v < nv; ++v) im.vtx_tri_start[v + 1] += im.vtx_tri_start[v];
  im.vtx_tri.resize(im.vtx_tri_start[nv]);
  std::vector<uint32_t> fill(im.vtx_tri_start.begin(), im.vtx_tri_start.end() - 1);
  for (size_t i = 0; i < nt; ++i)
    for (uint32_t v : m.triangles[i]) im.vtx_tri[fill[v]++] = uint32_t(i);
  // Connected components (triangles sharing a vertex), numbered by their lowest vertex; their
  // vertices in ascending order, grouped by component.
  std::vector<uint32_t> parent(nv);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (const auto& t : m.triangles)
    for (int k = 1; k < 3; ++k) {
      const uint32_t a = find(t[0]), b = find(t[size_t(k)]);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  im.comp_of_vtx.resize(nv);
  std::vector<uint32_t> count;
  for (size_t v = 0; v < nv; ++v) {
    const uint32_t r = find(uint32_t(v));
    if (r == v) {
      im.comp_of_vtx[v] = uint32_t(count.size());
      count.push_back(0);
    } else {
      im.comp_of_vtx[v] = im.comp_of_vtx[r];  // r < v: numbered already
    }
    ++count[im.comp_of_vtx[v]];
  }
  im.comp_start.assign(count.size() + 1, 0);
  for (size_t c = 0; c < count.size(); ++c) im.comp_start[c + 1] = im.comp_start[c] + count[c];
  im.comp_vtx.resize(nv);
  std::vector<uint32_t> at(im.comp_start.begin(), im.comp_start.end() - 1);
  for (size_t v = 0; v < nv; ++v) im.comp_vtx[at[im.comp_of_vtx[v]]++] = uint32_t(v);
}

CollisionMesh::~CollisionMesh() = default;
CollisionMesh::CollisionMesh(CollisionMesh&&) noexcept = default;
CollisionMesh& CollisionMesh::operator=(CollisionMesh&&) noexcept = default;

const Mesh& CollisionMesh::mesh() const { return *impl_->mesh; }
size_t CollisionMesh::node_count() const { return impl_->nodes.size(); }

CollisionResult collide(const CollisionMesh& a, const CollisionMesh& b, const Eigen::Isometry3d& T_a_b,
                        const CollisionOptions& options) {
  using namespace col;
  if (options.figures && !(std::isfinite(options.volume_cell_mm) && options.volume_cell_mm > 0))
    throw ArgumentError("collide: volume_cell_mm must be finite and > 0");
  Query q;
  q.a = &a.impl();
  q.b = &b.impl();
  q.m = make_motion(T_a_b);
  q.threads = options.threads > 0 ? options.threads : hardware_threads();
  CollisionResult result;
  const auto& bm = *q.b->mesh;
  const size_t nbv = bm.positions_mm.size();
  q.b_grid_mm.resize(nbv);
  Pool& pool = Pool::instance();
  const int workers = std::max(1, q.threads);
  if (nbv < 50000 || workers == 1) {
    map_and_round(q.m, bm.positions_mm.data(), 0, nbv, q.b_grid_mm.data());
  } else {
    pool.run(workers, [&](int w) {
      const size_t lo = nbv * size_t(w) / size_t(workers), hi = nbv * size_t(w + 1) / size_t(workers);
      map_and_round(q.m, bm.positions_mm.data(), lo, hi, q.b_grid_mm.data());
    });
  }
  if (!q.a->nodes.empty() && !q.b->nodes.empty()) {
    std::vector<Task> tasks = make_tasks(q, workers > 1 ? size_t(64 * workers) : 1);
    std::vector<Found> found(static_cast<size_t>(workers));
    std::atomic<size_t> next{0};
    auto work = [&](int w) {
      std::vector<Task> stack;
      Found& f = found[size_t(w)];
      for (;;) {
        const size_t i = next.fetch_add(1, std::memory_order_relaxed);
        if (i >= tasks.size()) break;
        descend(q, tasks[i], options.segments, f, stack);
      }
    };
    pool.run(std::min<int>(workers, int(tasks.size())), work);
    size_t np = 0, ns = 0;
    for (const auto& f : found) np += f.pairs.size(), ns += f.segments.size();
    result.pairs.reserve(np);
    for (const auto& f : found) result.pairs.insert(result.pairs.end(), f.pairs.begin(), f.pairs.end());
    std::sort(result.pairs.begin(), result.pairs.end());
    if (options.segments) {
      result.segments.reserve(ns);
      for (const auto& f : found) result.segments.insert(result.segments.end(), f.segments.begin(), f.segments.end());
      // Sort by pair, keeping each pair's own order (its segments come from one worker, in order).
      std::stable_sort(result.segments.begin(), result.segments.end(),
                       [](const IntersectionSegment& x, const IntersectionSegment& y) {
                         return x.a != y.a ? x.a < y.a : x.b < y.b;
                       });
      result.line_length_mm = chain_polylines(result.segments, result.polylines);
    }
  }
  if (options.figures) compute_figures(q, options, result);
  return result;
}

std::vector<TrianglePair> collide_brute_force(const Mesh& a, const Mesh& b, const Eigen::Isometry3d& T_a_b) {
  using namespace col;
  validate_mesh(a, "collide_brute_force");
  validate_mesh(b, "collide_brute_force");
  const Motion m = make_motion(T_a_b);
  const std::vector<P3> ga = round_own(a);
  std::vector<P3> gb(b.positions_mm.size());
  map_and_round(m, b.positions_mm.data(), 0, gb.size(), gb.data());
  std::vector<TrianglePair> pairs;
  for (size_t i = 0; i < a.triangles.size(); ++i) {
    const auto& t = a.triangles[i];
    const P3* tv[3] = {&ga[t[0]], &ga[t[1]], &ga[t[2]]};
    for (size_t j = 0; j < b.triangles.size(); ++j) {
      const auto& u = b.triangles[j];
      const P3* uv[3] = {&gb[u[0]], &gb[u[1]], &gb[u[2]]};
      if (tri_tri_intersect(tv, uv)) pairs.push_back({uint32_t(i), uint32_t(j)});
    }
  }
  return pairs;
}

bool triangles_intersect(const std::array<Eigen::Vector3d, 3>& t, const std::array<Eigen::Vector3d, 3>& u) {
  using namespace col;
  P3 g[6];
  for (int i = 0; i < 6; ++i) {
    const Eigen::Vector3d& p = i < 3 ? t[size_t(i)] : u[size_t(i - 3)];
    if (!finite_and_bounded(p.x()) || !finite_and_bounded(p.y()) || !finite_and_bounded(p.z()))
      throw ArgumentError("triangles_intersect: a vertex is not finite or beyond the coordinate limit");
    g[i] = {round_to_grid(p.x()), round_to_grid(p.y()), round_to_grid(p.z())};
  }
  const P3* tv[3] = {&g[0], &g[1], &g[2]};
  const P3* uv[3] = {&g[3], &g[4], &g[5]};
  return tri_tri_intersect(tv, uv);
}

}  // namespace og
