// Marching cubes, organised like flying edges: one pass counts intersected edges per voxel row
// and triangles per cell row, a prefix sum turns the counts into output offsets, and a second pass
// writes vertices and triangles straight into their final places. Both passes run in parallel over
// slices, and the output is identical whatever the thread count.
//
// The case table is generated (see build_case_table) rather than typed in: on every cube face, the
// intersection points are joined by segments, with the one face-ambiguous configuration (two
// diagonal inside corners) always resolved by separating the inside corners. The decision depends
// only on the face, so the two cells sharing a face agree and the surface has no cracks.
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif
#include <array>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <vector>

#include "engine/error.h"
#include "engine/isosurface.h"
#include "engine/parallel.h"

namespace og {
namespace {

// Corner c of a cell sits at offset (c & 1, (c >> 1) & 1, (c >> 2) & 1).
// Edges 0-3 run along x at (y, z) = (e & 1, e >> 1); edges 4-7 along y at (x, z) = ((e-4) & 1, (e-4) >> 1);
// edges 8-11 along z at (x, y) = ((e-8) & 1, (e-8) >> 1).
constexpr int kEdgeCorners[12][2] = {{0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3},
                                     {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

struct CaseTable {
  std::array<uint8_t, 256> tri_count{};
  std::array<std::array<uint8_t, 36>, 256> tri_edges{};  // up to 12 triangles (never more than 6 used)
};

Eigen::Vector3d corner_pos(int c) { return {double(c & 1), double((c >> 1) & 1), double((c >> 2) & 1)}; }
Eigen::Vector3d edge_mid(int e) {
  return 0.5 * (corner_pos(kEdgeCorners[e][0]) + corner_pos(kEdgeCorners[e][1]));
}
int find_edge(int a, int b) {
  for (int e = 0; e < 12; ++e)
    if ((kEdgeCorners[e][0] == a && kEdgeCorners[e][1] == b) || (kEdgeCorners[e][0] == b && kEdgeCorners[e][1] == a))
      return e;
  return -1;
}

// Whether two cell edges lie on a common cube face (their midpoints agree in one coordinate that is
// 0 or 1 for both).
bool share_face(int a, int b) {
  const Eigen::Vector3d ma = edge_mid(a), mb = edge_mid(b);
  for (int c = 0; c < 3; ++c)
    if (ma[c] != 0.5 && ma[c] == mb[c]) return true;
  return false;
}

CaseTable build_case_table() {
  // Faces as corner cycles (consecutive corners share an edge) with the outward normal of the cube.
  struct Face {
    int corners[4];
    Eigen::Vector3d normal;
  };
  const Face faces[6] = {
      {{0, 2, 6, 4}, {-1, 0, 0}}, {{1, 3, 7, 5}, {1, 0, 0}}, {{0, 1, 5, 4}, {0, -1, 0}},
      {{2, 3, 7, 6}, {0, 1, 0}},  {{0, 1, 3, 2}, {0, 0, -1}}, {{4, 5, 7, 6}, {0, 0, 1}},
  };
  CaseTable table;
  for (int cs = 0; cs < 256; ++cs) {
    auto inside = [&](int c) { return (cs >> c) & 1; };
    int next[12];
    std::fill(std::begin(next), std::end(next), -1);
    for (const Face& f : faces) {
      // Intersected edges of this face in cycle order, each with the corner on its inside end.
      std::vector<int> cut;
      std::vector<int> cut_inside_corner;
      for (int s = 0; s < 4; ++s) {
        int a = f.corners[s], b = f.corners[(s + 1) % 4];
        if (inside(a) != inside(b)) {
          cut.push_back(find_edge(a, b));
          cut_inside_corner.push_back(inside(a) ? a : b);
        }
      }
      std::vector<std::array<int, 2>> segments;
      std::vector<Eigen::Vector3d> toward_inside;
      if (cut.size() == 2) {
        Eigen::Vector3d in_c = Eigen::Vector3d::Zero(), out_c = Eigen::Vector3d::Zero();
        int n_in = 0, n_out = 0;
        for (int c : f.corners) (inside(c) ? (++n_in, in_c) : (++n_out, out_c)) += corner_pos(c);
        segments.push_back({cut[0], cut[1]});
        toward_inside.push_back(in_c / n_in - out_c / n_out);
      } else if (cut.size() == 4) {
        // Ambiguous face: separate the two inside corners. Each inside corner is the shared end
        // of two consecutive cut edges in the cycle.
        for (int s = 0; s < 4; ++s) {
          int e0 = cut[size_t(s)], e1 = cut[size_t((s + 1) % 4)];
          int c0 = cut_inside_corner[size_t(s)], c1 = cut_inside_corner[size_t((s + 1) % 4)];
          if (c0 == c1) {
            segments.push_back({e0, e1});
            toward_inside.push_back(corner_pos(c0) - 0.5 * (edge_mid(e0) + edge_mid(e1)));
          }
        }
      }
      for (size_t s = 0; s < segments.size(); ++s) {
        int a = segments[s][0], b = segments[s][1];
        // Traversal direction so the polygon's right-hand normal points to the outside (low) side:
        // d = n_face x u, with u pointing toward the inside corners within the face.
        Eigen::Vector3d d = f.normal.cross(toward_inside[s]);
        if (d.dot(edge_mid(b) - edge_mid(a)) < 0) std::swap(a, b);
        next[a] = b;
      }
    }
    // Chain segments into loops and fan-triangulate each loop.
    bool used[12] = {};
    int n_tri = 0;
    for (int start = 0; start < 12; ++start) {
      if (next[start] < 0 || used[start]) continue;
      std::vector<int> loop;
      for (int e = start; !used[e]; e = next[e]) {
        used[e] = true;
        loop.push_back(e);
      }
      // Fan from a vertex none of whose diagonals joins two points on one cube face: such a
      // diagonal could coincide with one of the neighbouring cell and make a non-manifold edge.
      const size_t n = loop.size();
      size_t apex = n;
      for (size_t s = 0; s < n && apex == n; ++s) {
        bool ok = true;
        for (size_t t = 2; t + 1 < n && ok; ++t) ok = !share_face(loop[s], loop[(s + t) % n]);
        if (ok) apex = s;
      }
      if (apex == n) apex = 0;  // no such vertex (does not happen for any case; see the tests)
      for (size_t t = 1; t + 1 < n; ++t) {
        table.tri_edges[size_t(cs)][size_t(3 * n_tri + 0)] = uint8_t(loop[apex]);
        table.tri_edges[size_t(cs)][size_t(3 * n_tri + 1)] = uint8_t(loop[(apex + t) % n]);
        table.tri_edges[size_t(cs)][size_t(3 * n_tri + 2)] = uint8_t(loop[(apex + t + 1) % n]);
        ++n_tri;
      }
    }
    table.tri_count[size_t(cs)] = uint8_t(n_tri);
  }
  return table;
}

const CaseTable& case_table() {
  static const CaseTable table = build_case_table();
  return table;
}

constexpr float kMinT = 1e-3f;

// Per-voxel-row counts and offsets. A voxel row (j, k) owns the edges leaving its voxels in +x,
// +y and +z.
}  // namespace

namespace iso_detail {
struct RowCounts {
  uint32_t x = 0, y = 0, z = 0;
};
}  // namespace iso_detail

namespace {

using iso_detail::RowCounts;

inline int popcount64(uint64_t w) { return __builtin_popcountll(w); }
inline int ctz64(uint64_t w) { return __builtin_ctzll(w); }

}  // namespace

struct IsoSurfaceExtractor::Scratch {
  std::vector<uint64_t> bits;
  std::vector<iso_detail::RowCounts> counts;
  std::vector<uint32_t> tri_counts;
  std::vector<uint32_t> row_base, tri_base;
};

namespace {

// Grid rows are bit sets: bit i of a row is 1 where the grid point is inside (value >= iso). Each
// row has `words` 64-bit words plus one zero word so that reading bit i + 1 is always safe.
class Extractor {
 public:
  Extractor(const Volume& v, const IsoSurfaceOptions& o, IsoSurfaceExtractor::Scratch& s)
      : vol_(v), opt_(o), table_(case_table()), bits_(s.bits), counts_(s.counts), tri_counts_(s.tri_counts),
        row_base_(s.row_base), tri_base_(s.tri_base) {
    pad_ = o.pad_border ? 1 : 0;
    nx_ = v.dims[0];
    ny_ = v.dims[1];
    nz_ = v.dims[2];
    gx_ = nx_ + 2 * pad_;
    gy_ = ny_ + 2 * pad_;
    gz_ = nz_ + 2 * pad_;
    words_ = (gx_ + 63) / 64;
    stride_ = size_t(words_) + 1;
    // Inside iff value >= iso; for integer voxels that is value >= ceil(iso).
    threshold_ = int(std::clamp(std::ceil(double(o.iso)), -32769.0, 32768.0));
    M_ = v.direction * v.spacing_mm.asDiagonal();
    flip_ = M_.determinant() < 0;
    grad_to_ct_f_ = (v.direction * v.spacing_mm.cwiseInverse().asDiagonal()).cast<float>();
    sx_ = 1;
    sy_ = ptrdiff_t(nx_);
    sz_ = ptrdiff_t(nx_) * ny_;
  }

  void run(Mesh& mesh) {
    // Sizes only: a reused mesh keeps its capacity, and every element is written below.
    if (gx_ < 2 || gy_ < 2 || gz_ < 2) {
      mesh.positions_mm.clear(), mesh.normals.clear(), mesh.triangles.clear();
      return;
    }
    threads_ = opt_.threads <= 0 ? hardware_threads() : opt_.threads;
    total_steps_ = 3L * gz_;
    classify();
    count();
    // Prefix sums: vertex offsets per voxel row, triangle offsets per cell row.
    const size_t rows = size_t(gy_) * size_t(gz_);
    row_base_.resize(rows + 1);
    tri_base_.resize(rows + 1);
    uint64_t vsum = 0, tsum = 0;
    for (size_t r = 0; r < rows; ++r) {
      row_base_[r] = uint32_t(vsum);
      tri_base_[r] = uint32_t(tsum);
      vsum += uint64_t(counts_[r].x) + counts_[r].y + counts_[r].z;
      tsum += tri_counts_[r];
      if (vsum > 0xFFFFFFF0ull || tsum > 0xFFFFFFF0ull) throw ArgumentError("iso-surface too large for 32-bit indices");
    }
    row_base_[rows] = uint32_t(vsum);
    tri_base_[rows] = uint32_t(tsum);
    mesh.positions_mm.resize(vsum);
    if (opt_.compute_normals) mesh.normals.resize(vsum);
    else mesh.normals.clear();
    mesh.triangles.resize(tsum);
    out_ = &mesh;
    emit();
    if (opt_.progress) opt_.progress->set(1.0f);
  }

 private:
  size_t grow(int j, int k) const { return size_t(k) * size_t(gy_) + size_t(j); }
  const uint64_t* bits_row(int j, int k) const { return bits_.data() + grow(j, k) * stride_; }
  uint64_t* bits_row(int j, int k) { return bits_.data() + grow(j, k) * stride_; }

  void step_done() {
    if (!opt_.progress) return;
    long d = done_.fetch_add(1, std::memory_order_relaxed) + 1;
    opt_.progress->set(0.99f * float(d) / float(total_steps_));
  }
  void check_cancel() const {
    if (opt_.progress && opt_.progress->cancel.load(std::memory_order_relaxed)) throw Cancelled();
  }

  // Pass 0: the inside bits of every grid row. Padding stays 0.
  void classify() {
    bits_.assign(size_t(gy_) * size_t(gz_) * stride_, 0);
    const int16_t thr = int16_t(std::clamp(threshold_, -32768, 32767));
    const bool all_inside = threshold_ <= -32768, none_inside = threshold_ > 32767;
    if (none_inside) return;
    parallel_for(nz_, 2, threads_, [&](long kb, long ke) {
      check_cancel();
      std::vector<uint64_t> tmp(size_t(words_) + 1);
      for (long k = kb; k < ke; ++k) {
        for (int j = 0; j < ny_; ++j) {
          const int16_t* src = vol_.voxels.data() + vol_.index(0, j, int(k));
          uint64_t* dst = bits_row(j + pad_, int(k) + pad_);
          uint64_t* out = dst;
          if (pad_) {
            std::fill(tmp.begin(), tmp.end(), 0);
            out = tmp.data();
          }
          pack_row(src, nx_, all_inside ? int16_t(-32768) : thr, out);
          if (pad_) {
            // Shift the row one bit up to leave the leading pad bit 0.
            uint64_t carry = 0;
            for (int w = 0; w < words_; ++w) {
              dst[w] = (tmp[size_t(w)] << 1) | carry;
              carry = tmp[size_t(w)] >> 63;
            }
          }
        }
        step_done();
      }
    });
  }

  // Bit i of out = (src[i] >= thr) for i < n; the words of out must be zero beyond n bits.
  static void pack_row(const int16_t* src, int n, int16_t thr, uint64_t* out) {
    int i = 0;
#if defined(__SSE2__)
    if (thr > -32768) {
      const __m128i t = _mm_set1_epi16(int16_t(thr - 1));  // v >= thr  <=>  v > thr - 1
      for (; i + 16 <= n; i += 16) {
        const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + i));
        const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + i + 8));
        const __m128i m = _mm_packs_epi16(_mm_cmpgt_epi16(a, t), _mm_cmpgt_epi16(b, t));
        const uint64_t bits = uint64_t(uint32_t(_mm_movemask_epi8(m)) & 0xFFFFu);
        out[i >> 6] |= bits << (i & 63);
      }
    }
#endif
    for (; i < n; ++i) out[i >> 6] |= uint64_t(src[i] >= thr) << (i & 63);
  }

  // Word w of row r shifted right by one bit (bit i holds row bit i + 1).
  static uint64_t shifted(const uint64_t* r, int w) { return (r[w] >> 1) | (r[w + 1] << 63); }
  // Mask of valid x-edge / cell positions in word w: i + 1 < gx.
  uint64_t valid_mask(int w) const {
    const int first = w * 64, last_valid = gx_ - 2;  // positions 0 .. gx-2
    if (last_valid >= first + 63) return ~0ull;
    if (last_valid < first) return 0;
    return (~0ull) >> (63 - (last_valid - first));
  }

  // Pass 1: edge counts per voxel row, then triangle counts per cell row.
  void count() {
    const size_t rows = size_t(gy_) * size_t(gz_);
    counts_.assign(rows, RowCounts{});
    tri_counts_.assign(rows, 0);
    parallel_for(gz_, 1, threads_, [&](long kb, long ke) {
      check_cancel();
      for (int k = int(kb); k < int(ke); ++k) {
        for (int j = 0; j < gy_; ++j) {
          const uint64_t* a = bits_row(j, k);
          RowCounts rc;
          for (int w = 0; w < words_; ++w) rc.x += uint32_t(popcount64((a[w] ^ shifted(a, w)) & valid_mask(w)));
          if (j + 1 < gy_) {
            const uint64_t* b = bits_row(j + 1, k);
            for (int w = 0; w < words_; ++w) rc.y += uint32_t(popcount64(a[w] ^ b[w]));
          }
          if (k + 1 < gz_) {
            const uint64_t* c = bits_row(j, k + 1);
            for (int w = 0; w < words_; ++w) rc.z += uint32_t(popcount64(a[w] ^ c[w]));
          }
          counts_[grow(j, k)] = rc;
        }
        step_done();
      }
    });
    parallel_for(gz_ - 1, 1, threads_, [&](long kb, long ke) {
      check_cancel();
      for (int k = int(kb); k < int(ke); ++k) {
        for (int j = 0; j + 1 < gy_; ++j) {
          uint32_t tris = 0;
          for_each_active_cell(j, k, [&](int, unsigned c) { tris += table_.tri_count[c]; });
          tri_counts_[grow(j, k)] = tris;
        }
      }
    });
  }

  // Calls fn(i, case) for every cell of cell row (j, k) that the surface crosses, in order of i.
  template <typename Fn>
  void for_each_active_cell(int j, int k, Fn&& fn) const {
    const uint64_t *a = bits_row(j, k), *b = bits_row(j + 1, k), *c = bits_row(j, k + 1), *d = bits_row(j + 1, k + 1);
    for (int w = 0; w < words_; ++w) {
      // Column i differs when its four corners are not all equal; cell i is crossed when column i
      // or column i + 1 differs, or row a changes between i and i + 1 (then all do, or some column
      // differs).
      const uint64_t e_lo = (a[w] ^ b[w]) | (a[w] ^ c[w]) | (a[w] ^ d[w]);
      const uint64_t e_hi = (a[w] ^ shifted(b, w)) | (a[w] ^ shifted(c, w)) | (a[w] ^ shifted(d, w)) | (a[w] ^ shifted(a, w));
      uint64_t m = (e_lo | e_hi) & valid_mask(w);
      while (m) {
        const int bit = ctz64(m);
        m &= m - 1;
        const int i = w * 64 + bit;
        auto two = [&](const uint64_t* r) { return unsigned((r[w] >> bit) & 1u) | unsigned(((bit == 63 ? r[w + 1] : r[w] >> (bit + 1)) & 1u) << 1); };
        fn(i, two(a) | (two(b) << 2) | (two(c) << 4) | (two(d) << 6));
      }
    }
  }

  bool is_pad(int gi, int gj, int gk) const {
    return pad_ && (gi == 0 || gj == 0 || gk == 0 || gi == gx_ - 1 || gj == gy_ - 1 || gk == gz_ - 1);
  }

  // Value gradient (index space, per voxel) at a real voxel by central differences, one-sided at
  // the volume border.
  Eigen::Vector3f gradient_ijk(const int16_t* p, int i, int j, int k) const {
    auto d = [p](int idx, int n, ptrdiff_t s) {
      if (idx > 0 && idx < n - 1) return 0.5f * (float(p[s]) - float(p[-s]));
      if (n == 1) return 0.0f;
      return idx == 0 ? float(p[s]) - float(p[0]) : float(p[0]) - float(p[-s]);
    };
    return {d(i, nx_, sx_), d(j, ny_, sy_), d(k, nz_, sz_)};
  }

  // Vertex on the grid edge from grid point (gi, gj, gk) along AXIS. `pad_row` says whether the
  // row (gj, gk) itself is padding or the edge leads into a padding row.
  template <int AXIS>
  void make_vertex(int gi, int gj, int gk, bool pad_row, uint32_t id) const {
    const bool padded = pad_row || (pad_ && (gi == 0 || gi + (AXIS == 0 ? 1 : 0) == gx_ - 1));
    const int i = gi - pad_, j = gj - pad_, k = gk - pad_;
    float t = 0.5f;  // cap half a voxel beyond the last voxel centre
    float v0 = 0, v1 = 0;
    const int16_t* p = nullptr;
    constexpr int axis = AXIS;
    const ptrdiff_t step = AXIS == 0 ? sx_ : AXIS == 1 ? sy_ : sz_;
    if (!padded) {
      p = vol_.voxels.data() + vol_.index(i, j, k);
      v0 = p[0];
      v1 = p[step];
      // Kept a thousandth of a voxel off the grid point: a voxel exactly at the threshold would
      // otherwise put the vertices of several edges at one position, and a format that welds by
      // position (STL) would then merge them into non-manifold geometry.
      t = std::clamp((opt_.iso - v0) / (v1 - v0), kMinT, 1.0f - kMinT);
    }
    Eigen::Vector3d idx(i, j, k);
    idx[axis] += double(t);
    out_->positions_mm[id] = (vol_.origin_mm + M_ * idx).cast<float>();
    if (out_->normals.empty()) return;
    Eigen::Vector3f n = Eigen::Vector3f::Zero();
    if (!padded) {
      const Eigen::Vector3f ga = gradient_ijk(p, i, j, k);
      const Eigen::Vector3f gb = gradient_ijk(p + step, i + (AXIS == 0), j + (AXIS == 1), k + (AXIS == 2));
      n = -(grad_to_ct_f_ * ((1.0f - t) * ga + t * gb));
    }
    const float len2 = n.squaredNorm();
    if (len2 > 1e-20f) {
      n *= 1.0f / std::sqrt(len2);
    } else {
      // A flat cap (the normal points out of the volume, toward the pad), or a flat gradient:
      // the edge direction toward its outside end.
      const bool toward_end = padded ? is_pad(gi + (AXIS == 0), gj + (AXIS == 1), gk + (AXIS == 2)) : v1 < v0;
      n = (toward_end ? 1.0f : -1.0f) * vol_.direction.col(axis).cast<float>();
    }
    out_->normals[id] = n;
  }

  // Pass 2: vertices of every voxel row and triangles of every cell row in each slice.
  void emit() {
    parallel_for(gz_, 1, threads_, [&](long kb, long ke) {
      check_cancel();
      for (int k = int(kb); k < int(ke); ++k) {
        for (int j = 0; j < gy_; ++j) emit_vertices(j, k);
        if (k + 1 < gz_)
          for (int j = 0; j + 1 < gy_; ++j) emit_triangles(j, k);
        step_done();
      }
    });
  }

  template <typename Fn>
  void for_each_bit(const uint64_t* a, const uint64_t* b, bool shift_b, bool mask_valid, Fn&& fn) const {
    for (int w = 0; w < words_; ++w) {
      uint64_t m = a[w] ^ (shift_b ? shifted(b, w) : b[w]);
      if (mask_valid) m &= valid_mask(w);
      while (m) {
        fn(w * 64 + ctz64(m));
        m &= m - 1;
      }
    }
  }

  void emit_vertices(int j, int k) const {
    const size_t r = grow(j, k);
    const RowCounts& rc = counts_[r];
    if ((rc.x | rc.y | rc.z) == 0) return;
    uint32_t id = row_base_[r];
    const uint64_t* a = bits_row(j, k);
    const bool row_pad = pad_ && (j == 0 || k == 0 || j == gy_ - 1 || k == gz_ - 1);
    if (rc.x) for_each_bit(a, a, true, true, [&](int i) { make_vertex<0>(i, j, k, row_pad, id++); });
    const bool y_pad = row_pad || (pad_ && j + 1 == gy_ - 1);
    if (rc.y) for_each_bit(a, bits_row(j + 1, k), false, false, [&](int i) { make_vertex<1>(i, j, k, y_pad, id++); });
    const bool z_pad = row_pad || (pad_ && k + 1 == gz_ - 1);
    if (rc.z) for_each_bit(a, bits_row(j, k + 1), false, false, [&](int i) { make_vertex<2>(i, j, k, z_pad, id++); });
  }

  void emit_triangles(int j, int k) const {
    const size_t r = grow(j, k);
    uint32_t t_out = tri_base_[r];
    if (tri_base_[r + 1] == t_out) return;
    // Vertex id counters: x-edge rows by (y, z); y-edge rows by z; z-edge rows by y. Each holds
    // the id of the next intersected edge of its row at or after the current cell.
    uint32_t xbase[2][2], ybase[2], zbase[2];
    for (int y = 0; y < 2; ++y)
      for (int z = 0; z < 2; ++z) xbase[y][z] = row_base_[grow(j + y, k + z)];
    for (int z = 0; z < 2; ++z) {
      const size_t rr = grow(j, k + z);
      ybase[z] = row_base_[rr] + counts_[rr].x;
    }
    for (int y = 0; y < 2; ++y) {
      const size_t rr = grow(j + y, k);
      zbase[y] = row_base_[rr] + counts_[rr].x + counts_[rr].y;
    }
    std::array<uint32_t, 3>* tris = out_->triangles.data();
    for_each_active_cell(j, k, [&](int, unsigned c) {
      auto in = [c](int corner) { return (c >> corner) & 1u; };
      uint32_t id[12];
      // x-edges (y, z): corners 2y+4z and 2y+4z+1
      id[0] = xbase[0][0];
      id[1] = xbase[1][0];
      id[2] = xbase[0][1];
      id[3] = xbase[1][1];
      // y-edges (x, z) in row (j, k+z) at position i + x
      const uint32_t ycross0 = in(0) ^ in(2), ycross1 = in(4) ^ in(6);
      id[4] = ybase[0];
      id[5] = ybase[0] + ycross0;
      id[6] = ybase[1];
      id[7] = ybase[1] + ycross1;
      // z-edges (x, y) in row (j+y, k) at position i + x
      const uint32_t zcross0 = in(0) ^ in(4), zcross1 = in(2) ^ in(6);
      id[8] = zbase[0];
      id[9] = zbase[0] + zcross0;
      id[10] = zbase[1];
      id[11] = zbase[1] + zcross1;
      const uint8_t* te = table_.tri_edges[c].data();
      for (int t = 0, nt = table_.tri_count[c]; t < nt; ++t) {
        const uint32_t v0 = id[te[3 * t]], v1 = id[te[3 * t + 1]], v2 = id[te[3 * t + 2]];
        tris[t_out++] = flip_ ? std::array<uint32_t, 3>{v0, v2, v1} : std::array<uint32_t, 3>{v0, v1, v2};
      }
      // Advance past this cell's x = 0 face and its x-edges. Cells the surface does not cross
      // have no intersected edges, so skipping them leaves the counters right.
      xbase[0][0] += in(0) ^ in(1);
      xbase[1][0] += in(2) ^ in(3);
      xbase[0][1] += in(4) ^ in(5);
      xbase[1][1] += in(6) ^ in(7);
      ybase[0] += ycross0;
      ybase[1] += ycross1;
      zbase[0] += zcross0;
      zbase[1] += zcross1;
    });
  }

  const Volume& vol_;
  const IsoSurfaceOptions& opt_;
  const CaseTable& table_;
  int pad_, nx_, ny_, nz_, gx_, gy_, gz_, words_, threshold_;
  size_t stride_;
  ptrdiff_t sx_, sy_, sz_;
  int threads_ = 1;
  bool flip_;
  Eigen::Matrix3d M_;
  Eigen::Matrix3f grad_to_ct_f_;
  std::vector<uint64_t>& bits_;
  std::vector<RowCounts>& counts_;
  std::vector<uint32_t>& tri_counts_;
  std::vector<uint32_t>&row_base_, &tri_base_;
  Mesh* out_ = nullptr;
  long total_steps_ = 1;
  std::atomic<long> done_{0};
};

}  // namespace

IsoSurfaceExtractor::IsoSurfaceExtractor() : scratch_(std::make_unique<Scratch>()) {}
IsoSurfaceExtractor::~IsoSurfaceExtractor() = default;

void IsoSurfaceExtractor::extract(const Volume& volume, const IsoSurfaceOptions& options, Mesh& out) {
  if (!std::isfinite(options.iso)) throw ArgumentError("iso-surface threshold is not a finite number");
  volume.validate();
  Extractor ex(volume, options, *scratch_);
  ex.run(out);
}

Mesh extract_isosurface(const Volume& volume, const IsoSurfaceOptions& options) {
  Mesh mesh;
  IsoSurfaceExtractor().extract(volume, options, mesh);
  return mesh;
}

}  // namespace og
