// Measurements and clean-up of triangle meshes.
//
// Edge topology is counted without sorting the whole edge list: every undirected edge is filed
// under its smaller vertex (a CSR table built in two linear passes), and each vertex's short list
// is sorted on its own. Components use union-find over vertices.
#include "engine/mesh_ops.h"

#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <string>
#include <unordered_map>
#include <vector>

#include <Eigen/Geometry>

#include "engine/error.h"
#include "engine/parallel.h"

namespace og {
namespace {

void check_indices(const Mesh& mesh, const char* fn) {
  const size_t nv = mesh.positions_mm.size();
  if (nv > std::numeric_limits<uint32_t>::max())
    throw ArgumentError(std::string(fn) + ": too many vertices for 32-bit indices");
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (uint32_t i : mesh.triangles[t])
      if (i >= nv)
        throw ArgumentError(std::string(fn) + ": triangle " + std::to_string(t) + " refers to vertex " +
                            std::to_string(i) + " of " + std::to_string(nv));
}

class UnionFind {
 public:
  explicit UnionFind(size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), uint32_t(0)); }
  uint32_t find(uint32_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];  // path halving
      x = parent_[x];
    }
    return x;
  }
  void unite(uint32_t a, uint32_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return;
    if (a < b) std::swap(a, b);  // the smaller index becomes the root: deterministic
    parent_[a] = b;
  }

 private:
  std::vector<uint32_t> parent_;
};

/// Component label (root vertex) of every vertex, through the triangles.
UnionFind components_of(const Mesh& mesh) {
  UnionFind uf(mesh.positions_mm.size());
  for (const auto& t : mesh.triangles) {
    uf.unite(t[0], t[1]);
    uf.unite(t[0], t[2]);
  }
  return uf;
}

/// Keeps the given triangles and the vertices they use (in their original order), with normals.
Mesh compact(const Mesh& mesh, std::vector<std::array<uint32_t, 3>> triangles) {
  constexpr uint32_t kUnused = std::numeric_limits<uint32_t>::max();
  std::vector<uint32_t> remap(mesh.positions_mm.size(), kUnused);
  for (const auto& t : triangles)
    for (uint32_t i : t) remap[i] = 0;
  Mesh out;
  const bool normals = mesh.normals.size() == mesh.positions_mm.size() && !mesh.normals.empty();
  uint32_t next = 0;
  for (size_t v = 0; v < remap.size(); ++v) {
    if (remap[v] == kUnused) continue;
    remap[v] = next++;
    out.positions_mm.push_back(mesh.positions_mm[v]);
    if (normals) out.normals.push_back(mesh.normals[v]);
  }
  for (auto& t : triangles)
    for (uint32_t& i : t) i = remap[i];
  out.triangles = std::move(triangles);
  return out;
}

/// CSR neighbour lists: the distinct vertices sharing an edge with each vertex.
struct Adjacency {
  std::vector<uint32_t> offsets;  // size nv + 1
  std::vector<uint32_t> neighbours;
};

Adjacency vertex_adjacency(const Mesh& mesh) {
  const size_t nv = mesh.positions_mm.size();
  std::vector<uint32_t> count(nv + 1, 0);
  for (const auto& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = t[size_t(e)], b = t[size_t((e + 1) % 3)];
      if (a == b) continue;
      ++count[a];
      ++count[b];
    }
  std::vector<size_t> start(nv + 1, 0);
  for (size_t v = 0; v < nv; ++v) start[v + 1] = start[v] + count[v];
  std::vector<uint32_t> all(start[nv]);
  std::vector<size_t> fill(start.begin(), start.end() - 1);
  for (const auto& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = t[size_t(e)], b = t[size_t((e + 1) % 3)];
      if (a == b) continue;
      all[fill[a]++] = b;
      all[fill[b]++] = a;
    }
  Adjacency adj;
  adj.offsets.resize(nv + 1, 0);
  adj.neighbours.reserve(all.size() / 2 + 1);
  for (size_t v = 0; v < nv; ++v) {
    auto b = all.begin() + std::ptrdiff_t(start[v]);
    auto e = all.begin() + std::ptrdiff_t(start[v + 1]);
    std::sort(b, e);
    e = std::unique(b, e);
    adj.neighbours.insert(adj.neighbours.end(), b, e);
    adj.offsets[v + 1] = uint32_t(adj.neighbours.size());
  }
  return adj;
}

/// One uniform-Laplacian step: p += factor * (mean of neighbours - p).
void laplacian_step(const Adjacency& adj, const std::vector<Eigen::Vector3f>& in,
                    std::vector<Eigen::Vector3f>& out, float factor) {
  const auto nv = long(in.size());
  parallel_for(nv, 16384, 0, [&](long b, long e) {
    for (long lv = b; lv < e; ++lv) {
      const auto v = size_t(lv);
      const uint32_t o0 = adj.offsets[v], o1 = adj.offsets[v + 1];
      if (o0 == o1) {
        out[v] = in[v];
        continue;
      }
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      for (uint32_t k = o0; k < o1; ++k) sum += in[adj.neighbours[k]];
      const Eigen::Vector3f mean = sum / float(o1 - o0);
      out[v] = in[v] + factor * (mean - in[v]);
    }
  });
}

}  // namespace

MeshTopology mesh_topology(const Mesh& mesh) {
  check_indices(mesh, "mesh_topology");
  const size_t nv = mesh.positions_mm.size();
  MeshTopology topo;

  // File each undirected edge {lo, hi} under lo, as (hi << 1 | direction), direction 1 when the
  // triangle runs hi -> lo.
  std::vector<size_t> start(nv + 1, 0);
  for (const auto& t : mesh.triangles)
    for (int e = 0; e < 3; ++e) {
      const uint32_t a = t[size_t(e)], b = t[size_t((e + 1) % 3)];
      if (a != b) ++start[size_t(std::min(a, b)) + 1];
    }
  for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<uint64_t> edges(start[nv]);
  {
    std::vector<size_t> fill(start.begin(), start.end() - 1);
    for (const auto& t : mesh.triangles)
      for (int e = 0; e < 3; ++e) {
        const uint32_t a = t[size_t(e)], b = t[size_t((e + 1) % 3)];
        if (a == b) continue;
        const uint32_t lo = std::min(a, b), hi = std::max(a, b);
        edges[fill[lo]++] = (uint64_t(hi) << 1) | uint64_t(a > b ? 1 : 0);
      }
  }
  for (size_t v = 0; v < nv; ++v) {
    auto b = edges.begin() + std::ptrdiff_t(start[v]);
    auto e = edges.begin() + std::ptrdiff_t(start[v + 1]);
    if (e - b > 1) std::sort(b, e);
    for (auto it = b; it != e;) {
      const uint64_t other = *it >> 1;
      size_t uses = 0, reversed = 0;
      for (; it != e && (*it >> 1) == other; ++it) {
        ++uses;
        reversed += size_t(*it & 1);
      }
      if (uses == 1) ++topo.boundary_edges;
      else if (uses >= 3) ++topo.non_manifold_edges;
      else if (reversed != 1) ++topo.inconsistent_edges;  // both triangles run it the same way
    }
  }

  if (!mesh.triangles.empty()) {
    UnionFind uf = components_of(mesh);
    std::vector<char> used(nv, 0);
    for (const auto& t : mesh.triangles)
      for (uint32_t i : t) used[i] = 1;
    for (uint32_t v = 0; v < nv; ++v)
      if (used[v] && uf.find(v) == v) ++topo.components;
  }
  return topo;
}

double mesh_area_mm2(const Mesh& mesh) {
  check_indices(mesh, "mesh_area_mm2");
  double area = 0.0;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.positions_mm[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.positions_mm[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.positions_mm[t[2]].cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

double mesh_signed_volume_mm3(const Mesh& mesh) {
  check_indices(mesh, "mesh_signed_volume_mm3");
  if (mesh.triangles.empty()) return 0.0;
  // Tetrahedra from a point near the mesh (its bounding-box centre) rather than the origin: the
  // same volume for a closed mesh, with far less cancellation when the mesh sits far from 0.
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
  Eigen::Vector3f hi = Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
  for (const auto& t : mesh.triangles)
    for (uint32_t i : t) {
      lo = lo.cwiseMin(mesh.positions_mm[i]);
      hi = hi.cwiseMax(mesh.positions_mm[i]);
    }
  const Eigen::Vector3d o = 0.5 * (lo.cast<double>() + hi.cast<double>());
  double six_v = 0.0;
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.positions_mm[t[0]].cast<double>() - o;
    const Eigen::Vector3d b = mesh.positions_mm[t[1]].cast<double>() - o;
    const Eigen::Vector3d c = mesh.positions_mm[t[2]].cast<double>() - o;
    six_v += a.dot(b.cross(c));
  }
  return six_v / 6.0;
}

Mesh largest_component(const Mesh& mesh) {
  check_indices(mesh, "largest_component");
  if (mesh.triangles.empty()) return Mesh{};
  UnionFind uf = components_of(mesh);
  std::vector<uint32_t> tri_root(mesh.triangles.size());
  std::vector<size_t> tris_per_root(mesh.positions_mm.size(), 0);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    tri_root[t] = uf.find(mesh.triangles[t][0]);
    ++tris_per_root[tri_root[t]];
  }
  // Most triangles wins; on a tie, the component holding the lowest vertex index.
  const auto best = uint32_t(std::max_element(tris_per_root.begin(), tris_per_root.end()) - tris_per_root.begin());
  std::vector<std::array<uint32_t, 3>> kept;
  kept.reserve(tris_per_root[best]);
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    if (tri_root[t] == best) kept.push_back(mesh.triangles[t]);
  return compact(mesh, std::move(kept));
}

Mesh smooth_taubin(const Mesh& mesh, int iterations, float lambda, float mu) {
  check_indices(mesh, "smooth_taubin");
  if (iterations < 0) throw ArgumentError("smooth_taubin: iterations must be >= 0, got " + std::to_string(iterations));
  if (!std::isfinite(lambda) || !std::isfinite(mu))
    throw ArgumentError("smooth_taubin: lambda and mu must be finite");
  Mesh out;
  out.triangles = mesh.triangles;
  out.positions_mm = mesh.positions_mm;
  if (iterations > 0 && !mesh.triangles.empty()) {
    const Adjacency adj = vertex_adjacency(mesh);
    std::vector<Eigen::Vector3f> tmp(out.positions_mm.size());
    for (int it = 0; it < iterations; ++it) {
      laplacian_step(adj, out.positions_mm, tmp, lambda);
      laplacian_step(adj, tmp, out.positions_mm, mu);
    }
  }
  compute_vertex_normals(out);
  return out;
}

Mesh simplify(const Mesh& mesh, float ratio) {
  if (!(ratio > 0.0f && ratio <= 1.0f))
    throw ArgumentError("simplify: ratio must be in (0, 1], got " + std::to_string(ratio));
  check_indices(mesh, "simplify");
  Mesh out;
  if (ratio == 1.0f || mesh.triangles.empty()) {
    out = compact(mesh, mesh.triangles);
  } else {
    const size_t index_count = mesh.triangles.size() * 3;
    const auto target_triangles = size_t(std::llround(double(ratio) * double(mesh.triangles.size())));
    const size_t target_index_count = std::max<size_t>(target_triangles, 1) * 3;
    // Error bound relative to the mesh extent: generous enough that the target is what stops the
    // simplifier on ordinary anatomy, tight enough that thin structures survive.
    constexpr float kTargetError = 1e-2f;
    static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float), "positions must be packed xyz floats");
    static_assert(sizeof(std::array<uint32_t, 3>) == 3 * sizeof(uint32_t), "triangles must be packed");
    std::vector<uint32_t> indices(index_count);
    const size_t n = meshopt_simplify(indices.data(), mesh.triangles.front().data(), index_count,
                                      mesh.positions_mm.front().data(), mesh.positions_mm.size(),
                                      sizeof(Eigen::Vector3f), target_index_count, kTargetError, 0, nullptr);
    std::vector<std::array<uint32_t, 3>> tris(n / 3);
    for (size_t t = 0; t < tris.size(); ++t) tris[t] = {indices[3 * t], indices[3 * t + 1], indices[3 * t + 2]};
    out = compact(mesh, std::move(tris));
  }
  out.normals.clear();
  compute_vertex_normals(out);
  return out;
}

void compute_vertex_normals(Mesh& mesh) {
  check_indices(mesh, "compute_vertex_normals");
  std::vector<Eigen::Vector3d> acc(mesh.positions_mm.size(), Eigen::Vector3d::Zero());
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.positions_mm[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.positions_mm[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.positions_mm[t[2]].cast<double>();
    const Eigen::Vector3d n = (b - a).cross(c - a);  // length = twice the area: area weighting
    for (uint32_t i : t) acc[i] += n;
  }
  mesh.normals.resize(mesh.positions_mm.size());
  for (size_t v = 0; v < acc.size(); ++v) {
    const double len = acc[v].norm();
    mesh.normals[v] = len > 0.0 ? Eigen::Vector3f((acc[v] / len).cast<float>()) : Eigen::Vector3f::Zero();
  }
}

Mesh make_icosphere(int subdivisions, float radius_mm, const Eigen::Vector3f& center_mm) {
  if (subdivisions < 0 || subdivisions > 10)
    throw ArgumentError("make_icosphere: subdivisions must be in [0, 10], got " + std::to_string(subdivisions));
  if (!std::isfinite(radius_mm) || !(radius_mm > 0.0f))
    throw ArgumentError("make_icosphere: radius must be finite and > 0, got " + std::to_string(radius_mm));
  if (!center_mm.allFinite()) throw ArgumentError("make_icosphere: centre must be finite");

  // Float throughout, in this order: the renderer's unit sphere is this mesh, so its pictures
  // depend on these exact values.
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  std::vector<Eigen::Vector3f> unit = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0}, {0, -1, t}, {0, 1, t},
                                       {0, -1, -t}, {0, 1, -t}, {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  for (auto& p : unit) p.normalize();
  std::vector<std::array<uint32_t, 3>> tris = {
      {0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
      {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},   {4, 9, 5}, {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};

  const size_t final_vertices = 10 * (size_t(1) << (2 * subdivisions)) + 2;
  unit.reserve(final_vertices);
  for (int level = 0; level < subdivisions; ++level) {
    // Each edge is split once; a new vertex's index is the order in which its edge is first met.
    std::unordered_map<uint64_t, uint32_t> mid;
    mid.reserve(tris.size() * 3 / 2);
    auto midpoint = [&](uint32_t a, uint32_t b) {
      const uint64_t key = (uint64_t(std::min(a, b)) << 32) | std::max(a, b);
      const auto [it, inserted] = mid.try_emplace(key, uint32_t(unit.size()));
      if (inserted) unit.push_back((unit[a] + unit[b]).normalized());
      return it->second;
    };
    std::vector<std::array<uint32_t, 3>> next;
    next.reserve(tris.size() * 4);
    for (const auto& f : tris) {
      const uint32_t ab = midpoint(f[0], f[1]), bc = midpoint(f[1], f[2]), ca = midpoint(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    tris = std::move(next);
  }

  Mesh m;
  m.triangles = std::move(tris);
  m.positions_mm.reserve(unit.size());
  for (const auto& p : unit) m.positions_mm.push_back(p * radius_mm + center_mm);
  m.normals = std::move(unit);
  return m;
}

Mesh make_box(const Eigen::Vector3f& min_mm, const Eigen::Vector3f& max_mm) {
  if (!min_mm.allFinite() || !max_mm.allFinite() || !(min_mm.array() < max_mm.array()).all())
    throw ArgumentError("make_box: corners must be finite with min < max on every axis");
  Mesh m;
  m.positions_mm.reserve(8);
  for (int i = 0; i < 8; ++i)
    m.positions_mm.emplace_back((i & 1) ? max_mm.x() : min_mm.x(), (i & 2) ? max_mm.y() : min_mm.y(),
                                (i & 4) ? max_mm.z() : min_mm.z());
  // Faces z = min, z = max, y = min, y = max, x = min, x = max.
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}

}  // namespace og
