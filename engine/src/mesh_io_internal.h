#pragma once
// Internal to og_engine: the helpers the mesh file readers and writers share (byte order, welding
// coincident positions, scanning ASCII formats, checks before writing). One format a file:
// mesh_stl.cpp, mesh_ply.cpp, mesh_obj.cpp, mesh_glb.cpp; mesh_io.cpp dispatches by extension.
#include <algorithm>
#include <bit>
#include <cerrno>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include <Eigen/Geometry>

#include "engine/file_io.h"
#include "engine/error.h"

#include "engine/mesh.h"

namespace og::mesh_io {

// ------------------------------------------------------------------------------------------------
// Files in and out

// ------------------------------------------------------------------------------------------------
// Byte helpers

template <typename T>
T byteswap_value(T v) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  std::reverse(b, b + sizeof(T));
  std::memcpy(&v, b, sizeof(T));
  return v;
}

/// Reads a T stored little-endian (big_endian = false) or big-endian at p.
template <typename T>
T load(const char* p, bool big_endian) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  if (big_endian != (std::endian::native == std::endian::big)) v = byteswap_value(v);
  return v;
}

template <typename T>
void append_le(std::string& out, T v) {
  if constexpr (std::endian::native == std::endian::big) v = byteswap_value(v);
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out.append(b, sizeof(T));
}

inline bool finite3(float x, float y, float z) {
  return std::isfinite(x) && std::isfinite(y) && std::isfinite(z);
}

inline Eigen::Vector3f unit_or_zero(const Eigen::Vector3f& n) {
  const float len = n.norm();
  return len > 0.0f && std::isfinite(len) ? Eigen::Vector3f(n / len) : Eigen::Vector3f::Zero();
}

inline void check_mesh_for_writing(const Mesh& mesh, const std::string& path) {
  const size_t nv = mesh.positions_mm.size();
  if (!mesh.normals.empty() && mesh.normals.size() != nv)
    throw ArgumentError(path + ": mesh has " + std::to_string(mesh.normals.size()) +
                        " normals for " + std::to_string(nv) + " vertices");
  if (nv > std::numeric_limits<uint32_t>::max())
    throw ArgumentError(path + ": too many vertices for 32-bit indices");
  if (mesh.triangles.size() > std::numeric_limits<uint32_t>::max())
    throw ArgumentError(path + ": too many triangles");
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    for (uint32_t i : mesh.triangles[t])
      if (i >= nv)
        throw ArgumentError(path + ": triangle " + std::to_string(t) + " refers to vertex " +
                            std::to_string(i) + " of " + std::to_string(nv));
}

// ------------------------------------------------------------------------------------------------
// Welding exactly coincident positions (STL): open-addressing hash table over the bit patterns.

class PositionWelder {
 public:
  PositionWelder(Mesh& mesh, size_t expected_corners) : mesh_(mesh) {
    size_t cap = 16;
    while (cap < expected_corners * 2) cap <<= 1;
    slots_.assign(cap, kEmpty);
    mesh_.positions_mm.reserve(expected_corners / 4 + 16);
  }

  uint32_t index_of(float x, float y, float z) {
    // -0 and +0 are the same point.
    if (x == 0.0f) x = 0.0f;
    if (y == 0.0f) y = 0.0f;
    if (z == 0.0f) z = 0.0f;
    const uint64_t h = hash(x, y, z);
    size_t mask = slots_.size() - 1;
    size_t s = size_t(h) & mask;
    while (true) {
      const uint32_t v = slots_[s];
      if (v == kEmpty) break;
      const Eigen::Vector3f& p = mesh_.positions_mm[v];
      if (p.x() == x && p.y() == y && p.z() == z) return v;
      s = (s + 1) & mask;
    }
    const auto idx = uint32_t(mesh_.positions_mm.size());
    mesh_.positions_mm.emplace_back(x, y, z);
    slots_[s] = idx;
    if (mesh_.positions_mm.size() * 2 > slots_.size()) grow();
    return idx;
  }

 private:
  static constexpr uint32_t kEmpty = std::numeric_limits<uint32_t>::max();

  static uint64_t hash(float x, float y, float z) {
    const uint64_t a = std::bit_cast<uint32_t>(x), b = std::bit_cast<uint32_t>(y),
                   c = std::bit_cast<uint32_t>(z);
    uint64_t h = a * 0x9E3779B97F4A7C15ull;
    h ^= (b + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full;
    h ^= (c + 0x165667B19E3779F9ull) * 0x94D049BB133111EBull;
    h ^= h >> 31;
    h *= 0xBF58476D1CE4E5B9ull;
    h ^= h >> 29;
    return h;
  }

  void grow() {
    std::vector<uint32_t> bigger(slots_.size() * 2, kEmpty);
    const size_t mask = bigger.size() - 1;
    for (uint32_t v = 0; v < mesh_.positions_mm.size(); ++v) {
      const Eigen::Vector3f& p = mesh_.positions_mm[v];
      size_t s = size_t(hash(p.x(), p.y(), p.z())) & mask;
      while (bigger[s] != kEmpty) s = (s + 1) & mask;
      bigger[s] = v;
    }
    slots_.swap(bigger);
  }

  Mesh& mesh_;
  std::vector<uint32_t> slots_;
};

// ------------------------------------------------------------------------------------------------
// Text scanning shared by the ASCII formats

inline bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

/// Whitespace-separated tokens over a buffer, with line numbers for messages.
class Tokenizer {
 public:
  Tokenizer(const char* begin, const char* end, size_t first_line = 1)
      : p_(begin), end_(end), line_(first_line) {}

  /// Next token, or an empty view at the end. line() is the token's line afterwards.
  std::string_view next() {
    skip_space();
    const char* b = p_;
    while (p_ < end_ && !is_space(*p_)) ++p_;
    return {b, size_t(p_ - b)};
  }
  /// The rest of the current line (without the newline), consumed.
  std::string_view rest_of_line() {
    const char* b = p_;
    while (p_ < end_ && *p_ != '\n') ++p_;
    std::string_view s(b, size_t(p_ - b));
    if (!s.empty() && s.back() == '\r') s.remove_suffix(1);
    return s;
  }
  bool at_end() {
    skip_space();
    return p_ >= end_;
  }
  size_t line() const { return line_; }
  size_t bytes_left() const { return size_t(end_ - p_); }

 private:
  void skip_space() {
    while (p_ < end_ && is_space(*p_)) {
      if (*p_ == '\n') ++line_;
      ++p_;
    }
  }
  const char* p_;
  const char* end_;
  size_t line_;
};

/// Parses a whole token as a floating-point number (no trailing characters). Returns false on
/// anything else. NaN and infinities parse; callers check finiteness where it matters.
template <typename F>
bool parse_number(std::string_view tok, F& out) {
  if (tok.empty()) return false;
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (*b == '+') ++b;  // from_chars rejects a leading '+', which writers do emit
  const auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && r.ptr == e;
}

inline bool parse_integer(std::string_view tok, long long& out) {
  if (tok.empty()) return false;
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (*b == '+') ++b;
  const auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && r.ptr == e;
}

inline std::string quoted(std::string_view s) {
  constexpr size_t kMax = 40;
  std::string q = "'";
  for (char c : s.substr(0, kMax)) q += (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) ? '?' : c;
  if (s.size() > kMax) q += "...";
  return q + "'";
}

inline std::string at_line(size_t line) { return "line " + std::to_string(line) + ": "; }

inline bool equals_ci(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  return true;
}


}  // namespace og::mesh_io
