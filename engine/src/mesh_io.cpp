// Mesh files: STL (binary/ASCII), PLY (ASCII, binary little/big endian), OBJ, glTF binary.
//
// Every reader loads the whole file into memory first, then parses from a byte range, so every
// count a file states can be checked against the bytes that are really there before anything is
// allocated for it. Every writer builds the whole file in memory and hands it to write_file_atomic()
// (engine/file_io.h), which writes a temporary file in the target's folder, fsyncs it and
// renames it over the target.
#include "engine/mesh_io.h"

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

// tinygltf (and the nlohmann/json it includes) is third-party code: keep its warnings out of ours.
// Images are never read or written, so stb is left out; the test binary includes tiny_gltf.h with
// the same two macros and links against the implementation compiled here.
#define TINYGLTF_IMPLEMENTATION
#include "tinygltf_include.h"

namespace og {
namespace {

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

bool finite3(float x, float y, float z) {
  return std::isfinite(x) && std::isfinite(y) && std::isfinite(z);
}

Eigen::Vector3f unit_or_zero(const Eigen::Vector3f& n) {
  const float len = n.norm();
  return len > 0.0f && std::isfinite(len) ? Eigen::Vector3f(n / len) : Eigen::Vector3f::Zero();
}

void check_mesh_for_writing(const Mesh& mesh, const std::string& path) {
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

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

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

bool parse_integer(std::string_view tok, long long& out) {
  if (tok.empty()) return false;
  const char* b = tok.data();
  const char* e = b + tok.size();
  if (*b == '+') ++b;
  const auto r = std::from_chars(b, e, out);
  return r.ec == std::errc() && r.ptr == e;
}

std::string quoted(std::string_view s) {
  constexpr size_t kMax = 40;
  std::string q = "'";
  for (char c : s.substr(0, kMax)) q += (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) ? '?' : c;
  if (s.size() > kMax) q += "...";
  return q + "'";
}

std::string at_line(size_t line) { return "line " + std::to_string(line) + ": "; }

bool equals_ci(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i])))
      return false;
  return true;
}

// ------------------------------------------------------------------------------------------------
// STL

constexpr size_t kStlHeader = 84;
constexpr size_t kStlFacet = 50;

Mesh read_binary_stl(const std::string& path, const std::string& bytes) {
  const uint32_t n = load<uint32_t>(bytes.data() + 80, false);
  Mesh mesh;
  PositionWelder weld(mesh, size_t(n) * 3);
  mesh.triangles.reserve(n);
  for (size_t f = 0; f < n; ++f) {
    const char* p = bytes.data() + kStlHeader + f * kStlFacet + 12;  // skip the stored normal
    std::array<uint32_t, 3> tri{};
    for (int c = 0; c < 3; ++c) {
      const float x = load<float>(p, false), y = load<float>(p + 4, false), z = load<float>(p + 8, false);
      if (!finite3(x, y, z))
        throw IoError(path, "facet " + std::to_string(f) + " has a non-finite coordinate");
      tri[size_t(c)] = weld.index_of(x, y, z);
      p += 12;
    }
    mesh.triangles.push_back(tri);
  }
  return mesh;
}

Mesh read_ascii_stl(const std::string& path, const std::string& bytes) {
  Tokenizer tok(bytes.data(), bytes.data() + bytes.size());
  Mesh mesh;
  // A facet takes at least ~100 bytes of text; reserve from that, never from a stated count.
  PositionWelder weld(mesh, bytes.size() / 100 * 3 + 3);
  auto expect = [&](std::string_view want) {
    const std::string_view t = tok.next();
    if (t.empty())
      throw IoError(path, at_line(tok.line()) + "unexpected end of file, expected '" + std::string(want) + "'");
    if (!equals_ci(t, want))
      throw IoError(path, at_line(tok.line()) + "expected '" + std::string(want) + "', found " + quoted(t));
  };
  auto number = [&](const char* what) {
    const std::string_view t = tok.next();
    float v = 0.0f;
    if (!parse_number(t, v))
      throw IoError(path, at_line(tok.line()) + "bad number " + quoted(t) + " in " + what);
    return v;
  };

  size_t solids = 0;
  while (!tok.at_end()) {
    expect("solid");
    tok.rest_of_line();  // the solid's name
    ++solids;
    while (true) {
      const std::string_view t = tok.next();
      if (t.empty()) throw IoError(path, at_line(tok.line()) + "unexpected end of file, expected 'endsolid'");
      if (equals_ci(t, "endsolid")) {
        tok.rest_of_line();
        break;
      }
      if (!equals_ci(t, "facet"))
        throw IoError(path, at_line(tok.line()) + "expected 'facet' or 'endsolid', found " + quoted(t));
      expect("normal");
      for (int i = 0; i < 3; ++i) number("a facet normal");  // recomputed from the corners when needed
      expect("outer");
      expect("loop");
      std::array<uint32_t, 3> tri{};
      for (int c = 0; c < 3; ++c) {
        expect("vertex");
        const float x = number("a vertex"), y = number("a vertex"), z = number("a vertex");
        if (!finite3(x, y, z)) throw IoError(path, at_line(tok.line()) + "non-finite vertex coordinate");
        tri[size_t(c)] = weld.index_of(x, y, z);
      }
      expect("endloop");
      expect("endfacet");
      mesh.triangles.push_back(tri);
    }
  }
  if (solids == 0) throw IoError(path, "empty file");
  return mesh;
}

/// True when the bytes look like text: no control characters other than whitespace.
bool looks_like_text(const std::string& bytes) {
  for (char ch : bytes) {
    const auto c = static_cast<unsigned char>(ch);
    if (c < 0x20 && c != '\t' && c != '\n' && c != '\r' && c != '\f' && c != '\v') return false;
  }
  return true;
}

bool starts_with_solid(const std::string& bytes) {
  size_t i = 0;
  while (i < bytes.size() && is_space(bytes[i])) ++i;
  return bytes.size() - i >= 5 && equals_ci(std::string_view(bytes).substr(i, 5), "solid") &&
         (bytes.size() - i == 5 || is_space(bytes[i + 5]));
}

// ------------------------------------------------------------------------------------------------
// PLY

enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

bool ply_type_from_name(std::string_view s, PlyType& t) {
  struct Entry { std::string_view name; PlyType type; };
  static constexpr Entry kTypes[] = {
      {"char", PlyType::Int8},     {"int8", PlyType::Int8},       {"uchar", PlyType::UInt8},
      {"uint8", PlyType::UInt8},   {"short", PlyType::Int16},     {"int16", PlyType::Int16},
      {"ushort", PlyType::UInt16}, {"uint16", PlyType::UInt16},   {"int", PlyType::Int32},
      {"int32", PlyType::Int32},   {"uint", PlyType::UInt32},     {"uint32", PlyType::UInt32},
      {"float", PlyType::Float32}, {"float32", PlyType::Float32}, {"double", PlyType::Float64},
      {"float64", PlyType::Float64}};
  for (const Entry& e : kTypes)
    if (e.name == s) {
      t = e.type;
      return true;
    }
  return false;
}

size_t ply_type_size(PlyType t) {
  switch (t) {
    case PlyType::Int8: case PlyType::UInt8: return 1;
    case PlyType::Int16: case PlyType::UInt16: return 2;
    case PlyType::Int32: case PlyType::UInt32: case PlyType::Float32: return 4;
    case PlyType::Float64: return 8;
  }
  return 1;
}

bool ply_type_is_integer(PlyType t) { return t != PlyType::Float32 && t != PlyType::Float64; }

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::UInt8;  // lists only
  PlyType type = PlyType::Float32;      // the value (or list item) type
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyFormat { Ascii, BinaryLE, BinaryBE };

/// Reads the values of one element instance, property by property, from binary or ASCII data.
class PlyValueReader {
 public:
  PlyValueReader(const std::string& path, const char* begin, const char* end, PlyFormat format,
                 size_t first_line)
      : path_(path), p_(begin), end_(end), format_(format), tok_(begin, end, first_line) {}

  /// One scalar as a double (integers up to 32 bits are exact).
  double scalar(PlyType t, const PlyElement& el, uint64_t item) {
    if (format_ == PlyFormat::Ascii) {
      const std::string_view s = tok_.next();
      if (s.empty()) throw truncated(el, item);
      if (ply_type_is_integer(t)) {
        long long v = 0;
        if (!parse_integer(s, v))
          throw IoError(path_, at_line(tok_.line()) + "bad integer " + quoted(s) + " in element '" + el.name + "'");
        return double(v);
      }
      double v = 0.0;
      if (!parse_number(s, v))
        throw IoError(path_, at_line(tok_.line()) + "bad number " + quoted(s) + " in element '" + el.name + "'");
      return v;
    }
    const size_t n = ply_type_size(t);
    if (size_t(end_ - p_) < n) throw truncated(el, item);
    const bool be = format_ == PlyFormat::BinaryBE;
    double v = 0.0;
    switch (t) {
      case PlyType::Int8: v = double(load<int8_t>(p_, be)); break;
      case PlyType::UInt8: v = double(load<uint8_t>(p_, be)); break;
      case PlyType::Int16: v = double(load<int16_t>(p_, be)); break;
      case PlyType::UInt16: v = double(load<uint16_t>(p_, be)); break;
      case PlyType::Int32: v = double(load<int32_t>(p_, be)); break;
      case PlyType::UInt32: v = double(load<uint32_t>(p_, be)); break;
      case PlyType::Float32: v = double(load<float>(p_, be)); break;
      case PlyType::Float64: v = load<double>(p_, be); break;
    }
    p_ += n;
    return v;
  }

  /// A list's item count, checked against the bytes left so that a lying count cannot make us
  /// allocate or loop absurdly.
  size_t list_count(const PlyProperty& prop, const PlyElement& el, uint64_t item) {
    const double c = scalar(prop.count_type, el, item);
    if (!(c >= 0.0) || c != std::floor(c))
      throw IoError(path_, "element '" + el.name + "' " + std::to_string(item) + ": bad list count");
    const size_t min_item_bytes = format_ == PlyFormat::Ascii ? 2 : ply_type_size(prop.type);
    if (c * double(min_item_bytes) > double(bytes_left()) + 1.0)
      throw IoError(path_, "element '" + el.name + "' " + std::to_string(item) + ": list of " +
                               std::to_string(uint64_t(c)) + " items runs past the end of the file");
    return size_t(c);
  }

  size_t bytes_left() const {
    return format_ == PlyFormat::Ascii ? tok_.bytes_left() : size_t(end_ - p_);
  }
  bool only_space_left() {
    if (format_ == PlyFormat::Ascii) return tok_.at_end();
    return p_ == end_;
  }

 private:
  IoError truncated(const PlyElement& el, uint64_t item) const {
    return IoError(path_, "truncated: element '" + el.name + "' " + std::to_string(item) + " of " +
                              std::to_string(el.count) + " is incomplete");
  }
  const std::string& path_;
  const char* p_;
  const char* end_;
  PlyFormat format_;
  Tokenizer tok_;
};

// ------------------------------------------------------------------------------------------------
// Extension dispatch

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

}  // namespace

// ================================================================================================
// STL

Mesh read_stl(const std::string& path) {
  const std::string bytes = read_whole_file(path);
  if (bytes.empty()) throw IoError(path, "empty file");
  // Binary when the size matches the facet count exactly: some binary exporters begin the header
  // with "solid", so the prefix alone decides nothing. ASCII when it starts with "solid" and is
  // text throughout.
  if (bytes.size() >= kStlHeader) {
    const uint32_t n = load<uint32_t>(bytes.data() + 80, false);
    if (uint64_t(bytes.size()) == kStlHeader + uint64_t(n) * kStlFacet) return read_binary_stl(path, bytes);
  }
  if (starts_with_solid(bytes) && looks_like_text(bytes)) return read_ascii_stl(path, bytes);
  if (bytes.size() < kStlHeader)
    throw IoError(path, "truncated: " + std::to_string(bytes.size()) +
                            " bytes is too short for a binary STL (84-byte header) and it is not ASCII STL");
  const uint32_t n = load<uint32_t>(bytes.data() + 80, false);
  throw IoError(path, "binary STL header states " + std::to_string(n) + " facets (" +
                          std::to_string(kStlHeader + uint64_t(n) * kStlFacet) + " bytes) but the file has " +
                          std::to_string(bytes.size()) + " bytes");
}

void write_stl(const Mesh& mesh, const std::string& path) {
  check_mesh_for_writing(mesh, path);
  std::string out;
  out.reserve(kStlHeader + mesh.triangles.size() * kStlFacet);
  std::string header = "OrthoGuide binary STL, units mm";  // must not begin with "solid"
  header.resize(80, ' ');
  out += header;
  append_le(out, uint32_t(mesh.triangles.size()));
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3f& a = mesh.positions_mm[t[0]];
    const Eigen::Vector3f& b = mesh.positions_mm[t[1]];
    const Eigen::Vector3f& c = mesh.positions_mm[t[2]];
    const Eigen::Vector3d n = (b - a).cast<double>().cross((c - a).cast<double>());
    const double len = n.norm();
    const Eigen::Vector3f unit = len > 0.0 ? Eigen::Vector3f((n / len).cast<float>()) : Eigen::Vector3f::Zero();
    for (int i = 0; i < 3; ++i) append_le(out, unit[i]);
    for (const Eigen::Vector3f* p : {&a, &b, &c})
      for (int i = 0; i < 3; ++i) append_le(out, (*p)[i]);
    append_le(out, uint16_t(0));
  }
  write_file_atomic(path, out);
}

// ================================================================================================
// PLY

Mesh read_ply(const std::string& path) {
  const std::string bytes = read_whole_file(path);
  // --- header: lines up to the one that reads "end_header"
  if (bytes.compare(0, 3, "ply") != 0 || (bytes.size() > 3 && bytes[3] != '\n' && bytes[3] != '\r'))
    throw IoError(path, "not a PLY file (no 'ply' magic line)");
  bool have_format = false;
  bool header_done = false;
  PlyFormat format = PlyFormat::Ascii;
  std::vector<PlyElement> elements;
  size_t line_no = 1;
  size_t data_begin = 0;
  {
    size_t pos = bytes.find('\n');
    pos = pos == std::string::npos ? bytes.size() : pos + 1;  // after "ply"
    while (pos < bytes.size() && !header_done) {
      ++line_no;
      size_t eol = bytes.find('\n', pos);
      if (eol == std::string::npos) eol = bytes.size();
      std::string_view line(bytes.data() + pos, eol - pos);
      pos = eol + 1;
      if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      Tokenizer words(line.data(), line.data() + line.size());
      const std::string_view kw = words.next();
      auto bad = [&](const std::string& what) {
        return IoError(path, "bad PLY header: " + at_line(line_no) + what);
      };
      if (kw.empty() || kw == "comment" || kw == "obj_info") continue;
      if (kw == "end_header") {
        if (eol == bytes.size()) throw bad("'end_header' line is not terminated");
        header_done = true;
        data_begin = pos;
      } else if (kw == "format") {
        const std::string_view f = words.next();
        const std::string_view v = words.next();
        if (f == "ascii") format = PlyFormat::Ascii;
        else if (f == "binary_little_endian") format = PlyFormat::BinaryLE;
        else if (f == "binary_big_endian") format = PlyFormat::BinaryBE;
        else throw bad("unknown format " + quoted(f));
        if (v != "1.0") throw bad("unsupported version " + quoted(v));
        have_format = true;
      } else if (kw == "element") {
        PlyElement el;
        el.name = std::string(words.next());
        const std::string_view c = words.next();
        long long count = 0;
        if (el.name.empty() || !parse_integer(c, count) || count < 0)
          throw bad("element needs a name and a count, found " + quoted(line));
        el.count = uint64_t(count);
        elements.push_back(std::move(el));
      } else if (kw == "property") {
        if (elements.empty()) throw bad("property before any element");
        PlyProperty prop;
        std::string_view t = words.next();
        if (t == "list") {
          prop.is_list = true;
          const std::string_view ct = words.next();
          if (!ply_type_from_name(ct, prop.count_type) || !ply_type_is_integer(prop.count_type))
            throw bad("bad list count type " + quoted(ct));
          t = words.next();
        }
        if (!ply_type_from_name(t, prop.type)) throw bad("unknown property type " + quoted(t));
        prop.name = std::string(words.next());
        if (prop.name.empty()) throw bad("property without a name");
        elements.back().properties.push_back(std::move(prop));
      } else {
        throw bad("unknown keyword " + quoted(kw));
      }
      if (!words.at_end()) throw bad("unexpected text after " + quoted(kw));
    }
  }
  if (!header_done) throw IoError(path, "bad PLY header: no 'end_header' line");
  if (!have_format) throw IoError(path, "bad PLY header: no 'format' line");

  // --- which element/properties hold what
  const PlyElement* vertex_el = nullptr;
  const PlyElement* face_el = nullptr;
  for (const PlyElement& el : elements) {
    if (el.name == "vertex") vertex_el = &el;
    if (el.name == "face") face_el = &el;
  }
  if (!vertex_el) throw IoError(path, "bad PLY header: no 'vertex' element");
  auto find_prop = [](const PlyElement& el, std::string_view name) -> int {
    for (size_t i = 0; i < el.properties.size(); ++i)
      if (el.properties[i].name == name) return int(i);
    return -1;
  };
  const int ix = find_prop(*vertex_el, "x"), iy = find_prop(*vertex_el, "y"), iz = find_prop(*vertex_el, "z");
  if (ix < 0 || iy < 0 || iz < 0) throw IoError(path, "bad PLY header: vertex element lacks x, y or z");
  for (int i : {ix, iy, iz})
    if (vertex_el->properties[size_t(i)].is_list) throw IoError(path, "bad PLY header: vertex coordinate is a list");
  const int inx = find_prop(*vertex_el, "nx"), iny = find_prop(*vertex_el, "ny"), inz = find_prop(*vertex_el, "nz");
  const bool have_normals = inx >= 0 && iny >= 0 && inz >= 0 && !vertex_el->properties[size_t(inx)].is_list &&
                            !vertex_el->properties[size_t(iny)].is_list && !vertex_el->properties[size_t(inz)].is_list;
  int iidx = -1;
  if (face_el) {
    iidx = find_prop(*face_el, "vertex_indices");
    if (iidx < 0) iidx = find_prop(*face_el, "vertex_index");
    if (iidx < 0 || !face_el->properties[size_t(iidx)].is_list)
      throw IoError(path, "bad PLY header: face element has no 'vertex_indices' list");
    if (!ply_type_is_integer(face_el->properties[size_t(iidx)].type))
      throw IoError(path, "bad PLY header: face vertex indices are not integers");
  }
  if (vertex_el->count > std::numeric_limits<uint32_t>::max())
    throw IoError(path, "too many vertices for 32-bit indices");

  // --- every element needs at least this many bytes per item: check counts before allocating
  const size_t data_bytes = bytes.size() - data_begin;
  for (const PlyElement& el : elements) {
    size_t min_bytes = 0;
    for (const PlyProperty& p : el.properties)
      min_bytes += format == PlyFormat::Ascii ? 2 : ply_type_size(p.is_list ? p.count_type : p.type);
    if (format == PlyFormat::Ascii && min_bytes > 0) --min_bytes;  // the last separator may be missing at EOF
    if (min_bytes > 0 && el.count > data_bytes / min_bytes + 1)
      throw IoError(path, "truncated: header states " + std::to_string(el.count) + " '" + el.name +
                              "' elements but only " + std::to_string(data_bytes) + " bytes of data follow");
    if (min_bytes == 0 && el.count > 0) throw IoError(path, "bad PLY header: element '" + el.name + "' has no properties");
  }

  // --- data
  Mesh mesh;
  const auto nv = uint32_t(vertex_el->count);
  PlyValueReader rd(path, bytes.data() + data_begin, bytes.data() + bytes.size(), format, line_no + 1);
  std::vector<double> values;
  for (const PlyElement& el : elements) {
    const bool is_vertex = &el == vertex_el;
    const bool is_face = &el == face_el;
    if (is_vertex) {
      mesh.positions_mm.reserve(nv);
      if (have_normals) mesh.normals.reserve(nv);
    }
    if (is_face) mesh.triangles.reserve(size_t(el.count));
    values.assign(el.properties.size(), 0.0);
    std::vector<uint32_t> poly;
    for (uint64_t item = 0; item < el.count; ++item) {
      for (size_t pi = 0; pi < el.properties.size(); ++pi) {
        const PlyProperty& prop = el.properties[pi];
        if (!prop.is_list) {
          values[pi] = rd.scalar(prop.type, el, item);
          continue;
        }
        const size_t n = rd.list_count(prop, el, item);
        const bool wanted = is_face && int(pi) == iidx;
        if (wanted) poly.clear();
        for (size_t k = 0; k < n; ++k) {
          const double v = rd.scalar(prop.type, el, item);
          if (!wanted) continue;
          if (!(v >= 0.0 && v < double(nv)))
            throw IoError(path, "face " + std::to_string(item) + ": vertex index " +
                                    std::to_string(static_cast<long long>(v)) + " out of range (" +
                                    std::to_string(nv) + " vertices)");
          poly.push_back(uint32_t(v));
        }
        if (wanted) {
          if (poly.size() < 3)
            throw IoError(path, "face " + std::to_string(item) + " has " + std::to_string(poly.size()) +
                                    " vertices (at least 3 needed)");
          for (size_t k = 1; k + 1 < poly.size(); ++k) mesh.triangles.push_back({poly[0], poly[k], poly[k + 1]});
        }
      }
      if (is_vertex) {
        const auto x = float(values[size_t(ix)]), y = float(values[size_t(iy)]), z = float(values[size_t(iz)]);
        if (!finite3(x, y, z))
          throw IoError(path, "vertex " + std::to_string(item) + " has a non-finite coordinate");
        mesh.positions_mm.emplace_back(x, y, z);
        if (have_normals) {
          const Eigen::Vector3f n{float(values[size_t(inx)]), float(values[size_t(iny)]), float(values[size_t(inz)])};
          if (!finite3(n.x(), n.y(), n.z()))
            throw IoError(path, "vertex " + std::to_string(item) + " has a non-finite normal");
          mesh.normals.push_back(unit_or_zero(n));
        }
      }
    }
  }
  if (!rd.only_space_left() && format == PlyFormat::Ascii)
    throw IoError(path, "unexpected data after the last element");
  return mesh;
}

void write_ply(const Mesh& mesh, const std::string& path) {
  check_mesh_for_writing(mesh, path);
  const bool normals = !mesh.normals.empty();
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment OrthoGuide, units mm\nelement vertex " +
                    std::to_string(mesh.positions_mm.size()) +
                    "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) out += "property float nx\nproperty float ny\nproperty float nz\n";
  out += "element face " + std::to_string(mesh.triangles.size()) +
         "\nproperty list uchar uint vertex_indices\nend_header\n";
  out.reserve(out.size() + mesh.positions_mm.size() * (normals ? 24 : 12) + mesh.triangles.size() * 13);
  for (size_t v = 0; v < mesh.positions_mm.size(); ++v) {
    for (int i = 0; i < 3; ++i) append_le(out, mesh.positions_mm[v][i]);
    if (normals)
      for (int i = 0; i < 3; ++i) append_le(out, mesh.normals[v][i]);
  }
  for (const auto& t : mesh.triangles) {
    append_le(out, uint8_t(3));
    for (uint32_t i : t) append_le(out, i);
  }
  write_file_atomic(path, out);
}

// ================================================================================================
// OBJ

Mesh read_obj(const std::string& path) {
  const std::string bytes = read_whole_file(path);
  std::vector<Eigen::Vector3f> positions, normals;
  struct Corner { uint32_t v; int64_t n; };  // n < 0: no normal
  std::vector<Corner> corners;               // all face corners, faces fanned afterwards
  std::vector<uint32_t> face_sizes;
  std::vector<size_t> face_lines;
  bool any_faces = false;

  const char* p = bytes.data();
  const char* end = p + bytes.size();
  size_t line_no = 0;
  std::vector<std::string_view> words;
  while (p < end) {
    ++line_no;
    const char* eol = static_cast<const char*>(std::memchr(p, '\n', size_t(end - p)));
    if (!eol) eol = end;
    std::string_view line(p, size_t(eol - p));
    p = eol + (eol < end ? 1 : 0);
    if (const size_t hash = line.find('#'); hash != std::string_view::npos) line = line.substr(0, hash);
    words.clear();
    Tokenizer tok(line.data(), line.data() + line.size());
    for (std::string_view w = tok.next(); !w.empty(); w = tok.next()) words.push_back(w);
    if (words.empty()) continue;
    const std::string_view kw = words[0];
    auto bad = [&](const std::string& what) { return IoError(path, at_line(line_no) + what); };
    if (kw == "v" || kw == "vn") {
      if (words.size() < 4) throw bad("'" + std::string(kw) + "' needs three numbers");
      float xyz[3] = {0.0f, 0.0f, 0.0f};
      for (size_t i = 0; i < 3; ++i)
        if (!parse_number(words[i + 1], xyz[i])) throw bad("bad number " + quoted(words[i + 1]));
      for (size_t i = 4; i < words.size(); ++i) {  // w or vertex colours: checked, not kept
        float extra = 0.0f;
        if (!parse_number(words[i], extra)) throw bad("bad number " + quoted(words[i]));
      }
      if (!finite3(xyz[0], xyz[1], xyz[2])) throw bad("non-finite coordinate");
      (kw == "v" ? positions : normals).emplace_back(xyz[0], xyz[1], xyz[2]);
    } else if (kw == "f") {
      if (words.size() < 4) throw bad("face with fewer than 3 vertices");
      any_faces = true;
      for (size_t i = 1; i < words.size(); ++i) {
        // v, v/vt, v//vn or v/vt/vn
        const std::string_view w = words[i];
        std::string_view parts[3];
        size_t np = 0, start = 0;
        while (true) {
          const size_t slash = w.find('/', start);
          if (np == 3) throw bad("bad face vertex " + quoted(w));
          parts[np++] = w.substr(start, slash == std::string_view::npos ? std::string_view::npos : slash - start);
          if (slash == std::string_view::npos) break;
          start = slash + 1;
        }
        auto resolve = [&](std::string_view s, size_t count, const char* what) -> int64_t {
          long long idx = 0;
          if (!parse_integer(s, idx) || idx == 0) throw bad("bad " + std::string(what) + " index " + quoted(s));
          // Negative indices count back from the last one defined so far; positive ones are
          // checked at the end (a few writers put faces before vertices).
          if (idx < 0) {
            if (uint64_t(-idx) > count)
              throw bad(std::string(what) + " index " + std::to_string(idx) + " out of range (" +
                        std::to_string(count) + " defined so far)");
            return int64_t(count) + idx;
          }
          return idx - 1;
        };
        Corner c{};
        const int64_t v = resolve(parts[0], positions.size(), "vertex");
        if (v > int64_t(std::numeric_limits<uint32_t>::max() - 1)) throw bad("vertex index out of range");
        c.v = uint32_t(v);
        if (np >= 2 && !parts[1].empty()) {
          long long vt = 0;  // texture coordinates are not kept, but must be well formed
          if (!parse_integer(parts[1], vt) || vt == 0) throw bad("bad texture index " + quoted(parts[1]));
        }
        c.n = (np == 3) ? resolve(parts[2], normals.size(), "normal") : -1;
        corners.push_back(c);
      }
      face_sizes.push_back(uint32_t(words.size() - 1));
      face_lines.push_back(line_no);
    }
    // Everything else (vt, vp, o, g, s, usemtl, mtllib, l, p, ...) carries nothing we keep.
  }
  if (positions.empty() && !any_faces) throw IoError(path, "no vertices or faces (not an OBJ file?)");

  Mesh mesh;
  mesh.positions_mm = std::move(positions);
  const size_t nv = mesh.positions_mm.size();
  if (nv > std::numeric_limits<uint32_t>::max()) throw IoError(path, "too many vertices for 32-bit indices");
  size_t k = 0;
  for (size_t f = 0; f < face_sizes.size(); ++f) {
    for (size_t i = 0; i < face_sizes[f]; ++i) {
      const Corner& c = corners[k + i];
      if (c.v >= nv)
        throw IoError(path, at_line(face_lines[f]) + "vertex index " + std::to_string(uint64_t(c.v) + 1) +
                                " out of range (" + std::to_string(nv) + " vertices)");
      if (c.n >= int64_t(normals.size()))
        throw IoError(path, at_line(face_lines[f]) + "normal index " + std::to_string(c.n + 1) +
                                " out of range (" + std::to_string(normals.size()) + " normals)");
    }
    for (size_t i = 1; i + 1 < face_sizes[f]; ++i)
      mesh.triangles.push_back({corners[k].v, corners[k + i].v, corners[k + i + 1].v});
    k += face_sizes[f];
  }

  // Per-vertex normals only when every vertex gets exactly one normal from its corners.
  if (!normals.empty() && !corners.empty()) {
    std::vector<int64_t> chosen(nv, -1);
    bool ok = true;
    for (const Corner& c : corners) {
      if (c.n < 0) { ok = false; break; }
      int64_t& ch = chosen[c.v];
      if (ch < 0) ch = c.n;
      else if (ch != c.n && normals[size_t(ch)] != normals[size_t(c.n)]) { ok = false; break; }
    }
    if (ok && std::all_of(chosen.begin(), chosen.end(), [](int64_t c) { return c >= 0; })) {
      mesh.normals.reserve(nv);
      for (int64_t c : chosen) mesh.normals.push_back(unit_or_zero(normals[size_t(c)]));
    }
  }
  return mesh;
}

// ================================================================================================
// glTF binary

void write_glb(const Mesh& mesh, const std::string& path, const std::string& name) {
  check_mesh_for_writing(mesh, path);
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "OrthoGuide";
  {
    tinygltf::Value::Object extras;
    extras["units"] = tinygltf::Value(std::string("mm"));
    extras["note"] = tinygltf::Value(std::string(
        "positions are in millimetres; the node scale of 0.001 converts them to the metres of glTF"));
    model.asset.extras = tinygltf::Value(std::move(extras));
  }

  tinygltf::Node node;
  node.name = name;
  node.scale = {0.001, 0.001, 0.001};

  if (!mesh.triangles.empty()) {
    const size_t nv = mesh.positions_mm.size();
    const bool normals = !mesh.normals.empty();
    tinygltf::Buffer buffer;
    std::string data;
    data.reserve(nv * (normals ? 24 : 12) + mesh.triangles.size() * 12);
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
    Eigen::Vector3f hi = Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
    for (const Eigen::Vector3f& v : mesh.positions_mm) {
      for (int i = 0; i < 3; ++i) append_le(data, v[i]);
      lo = lo.cwiseMin(v);
      hi = hi.cwiseMax(v);
    }
    const size_t normals_offset = data.size();
    if (normals)
      for (const Eigen::Vector3f& n : mesh.normals)
        for (int i = 0; i < 3; ++i) append_le(data, n[i]);
    const size_t indices_offset = data.size();
    for (const auto& t : mesh.triangles)
      for (uint32_t i : t) append_le(data, i);
    buffer.data.assign(data.begin(), data.end());
    model.buffers.push_back(std::move(buffer));

    auto add_view = [&](size_t offset, size_t length, int target) {
      tinygltf::BufferView view;
      view.buffer = 0;
      view.byteOffset = offset;
      view.byteLength = length;
      view.target = target;
      model.bufferViews.push_back(std::move(view));
      return int(model.bufferViews.size() - 1);
    };
    auto add_accessor = [&](int view, int component, size_t count, int type) {
      tinygltf::Accessor acc;
      acc.bufferView = view;
      acc.byteOffset = 0;
      acc.componentType = component;
      acc.count = count;
      acc.type = type;
      model.accessors.push_back(std::move(acc));
      return int(model.accessors.size() - 1);
    };

    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    const int pos_acc = add_accessor(add_view(0, nv * 12, TINYGLTF_TARGET_ARRAY_BUFFER),
                                     TINYGLTF_COMPONENT_TYPE_FLOAT, nv, TINYGLTF_TYPE_VEC3);
    model.accessors[size_t(pos_acc)].minValues = {lo.x(), lo.y(), lo.z()};
    model.accessors[size_t(pos_acc)].maxValues = {hi.x(), hi.y(), hi.z()};
    prim.attributes["POSITION"] = pos_acc;
    if (normals)
      prim.attributes["NORMAL"] = add_accessor(add_view(normals_offset, nv * 12, TINYGLTF_TARGET_ARRAY_BUFFER),
                                               TINYGLTF_COMPONENT_TYPE_FLOAT, nv, TINYGLTF_TYPE_VEC3);
    prim.indices = add_accessor(
        add_view(indices_offset, mesh.triangles.size() * 12, TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER),
        TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, mesh.triangles.size() * 3, TINYGLTF_TYPE_SCALAR);

    tinygltf::Mesh gmesh;
    gmesh.name = name;
    gmesh.primitives.push_back(std::move(prim));
    model.meshes.push_back(std::move(gmesh));
    node.mesh = 0;
  }
  model.nodes.push_back(std::move(node));
  tinygltf::Scene scene;
  scene.nodes.push_back(0);
  model.scenes.push_back(std::move(scene));
  model.defaultScene = 0;

  std::ostringstream glb(std::ios::binary);
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, glb, false, true))
    throw IoError(path, "glTF serialisation failed");
  write_file_atomic(path, glb.view());
}

// ================================================================================================
// Dispatch

namespace {

bool ignore_image(tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) {
  return true;  // textures are not read: only the geometry matters here
}

// The bytes an accessor covers, element by element: (base pointer, stride, count).
struct AccessorView {
  const unsigned char* data = nullptr;
  size_t stride = 0, count = 0;
  int component = 0, type = 0;
};

AccessorView view_of(const tinygltf::Model& m, int index, const std::string& path) {
  if (index < 0 || size_t(index) >= m.accessors.size()) throw IoError(path, "accessor index out of range");
  const tinygltf::Accessor& a = m.accessors[size_t(index)];
  if (a.bufferView < 0 || size_t(a.bufferView) >= m.bufferViews.size()) throw IoError(path, "accessor without a buffer view");
  const tinygltf::BufferView& v = m.bufferViews[size_t(a.bufferView)];
  if (v.buffer < 0 || size_t(v.buffer) >= m.buffers.size()) throw IoError(path, "buffer index out of range");
  const tinygltf::Buffer& b = m.buffers[size_t(v.buffer)];
  const int ncomp = tinygltf::GetNumComponentsInType(static_cast<uint32_t>(a.type));
  const int csize = tinygltf::GetComponentSizeInBytes(static_cast<uint32_t>(a.componentType));
  if (ncomp <= 0 || csize <= 0) throw IoError(path, "accessor of an unknown type");
  const size_t elem = size_t(ncomp) * size_t(csize);
  const size_t stride = v.byteStride ? v.byteStride : elem;
  const size_t start = v.byteOffset + a.byteOffset;
  if (a.count > 0 && (start + stride * (a.count - 1) + elem > b.data.size() || a.byteOffset + stride * (a.count - 1) + elem > v.byteLength))
    throw IoError(path, "accessor runs past its buffer");
  return {b.data.data() + start, stride, a.count, a.componentType, a.type};
}

Eigen::Matrix4d node_local(const tinygltf::Node& n) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  if (n.matrix.size() == 16) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) M(r, c) = n.matrix[size_t(4 * c + r)];  // column-major
    return M;
  }
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  if (n.translation.size() == 3) T.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4) T.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]).normalized());
  if (n.scale.size() == 3) T.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return T.matrix();
}

void append_node(const tinygltf::Model& m, int index, const Eigen::Matrix4d& parent, Mesh& out, bool& all_normals,
                 const std::string& path, int depth) {
  if (index < 0 || size_t(index) >= m.nodes.size() || depth > 64) throw IoError(path, "bad node tree");
  const tinygltf::Node& node = m.nodes[size_t(index)];
  const Eigen::Matrix4d W = parent * node_local(node);
  if (node.mesh >= 0) {
    if (size_t(node.mesh) >= m.meshes.size()) throw IoError(path, "mesh index out of range");
    const Eigen::Matrix3d N = W.topLeftCorner<3, 3>().inverse().transpose();
    for (const tinygltf::Primitive& prim : m.meshes[size_t(node.mesh)].primitives) {
      if (prim.mode != -1 && prim.mode != TINYGLTF_MODE_TRIANGLES) continue;
      const auto pos_it = prim.attributes.find("POSITION");
      if (pos_it == prim.attributes.end()) continue;
      const AccessorView pv = view_of(m, pos_it->second, path);
      if (pv.component != TINYGLTF_COMPONENT_TYPE_FLOAT || pv.type != TINYGLTF_TYPE_VEC3) throw IoError(path, "POSITION is not float VEC3");
      const auto nrm_it = prim.attributes.find("NORMAL");
      std::optional<AccessorView> nv;
      if (nrm_it != prim.attributes.end()) {
        nv = view_of(m, nrm_it->second, path);
        if (nv->component != TINYGLTF_COMPONENT_TYPE_FLOAT || nv->type != TINYGLTF_TYPE_VEC3 || nv->count != pv.count) nv.reset();
      }
      if (!nv) all_normals = false;
      const size_t base = out.positions_mm.size();
      for (size_t i = 0; i < pv.count; ++i) {
        float p[3];
        std::memcpy(p, pv.data + i * pv.stride, sizeof p);
        const Eigen::Vector4d q = W * Eigen::Vector4d(p[0], p[1], p[2], 1.0);
        out.positions_mm.push_back((q.head<3>() * 1000.0).cast<float>());
        if (nv) {
          float nn[3];
          std::memcpy(nn, nv->data + i * nv->stride, sizeof nn);
          const Eigen::Vector3d n3 = N * Eigen::Vector3d(nn[0], nn[1], nn[2]);
          out.normals.push_back(n3.norm() > 0 ? Eigen::Vector3f(n3.normalized().cast<float>()) : Eigen::Vector3f::Zero());
        }
      }
      std::vector<uint32_t> idx;
      if (prim.indices >= 0) {
        const AccessorView iv = view_of(m, prim.indices, path);
        if (iv.type != TINYGLTF_TYPE_SCALAR) throw IoError(path, "indices are not scalars");
        idx.resize(iv.count);
        for (size_t i = 0; i < iv.count; ++i) {
          const unsigned char* e = iv.data + i * iv.stride;
          if (iv.component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE) idx[i] = *e;
          else if (iv.component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT) {
            uint16_t v;
            std::memcpy(&v, e, sizeof v);
            idx[i] = v;
          } else if (iv.component == TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT) std::memcpy(&idx[i], e, sizeof(uint32_t));
          else throw IoError(path, "indices of an unsupported component type");
          if (idx[i] >= pv.count) throw IoError(path, "index out of range");
        }
      } else {
        idx.resize(pv.count);
        for (size_t i = 0; i < pv.count; ++i) idx[i] = uint32_t(i);
      }
      if (idx.size() % 3 != 0) throw IoError(path, "triangle indices not a multiple of 3");
      const bool flip = W.topLeftCorner<3, 3>().determinant() < 0;
      for (size_t t = 0; t + 2 < idx.size(); t += 3) {
        const uint32_t a = uint32_t(base) + idx[t], b = uint32_t(base) + idx[t + 1], c = uint32_t(base) + idx[t + 2];
        out.triangles.push_back(flip ? std::array<uint32_t, 3>{a, c, b} : std::array<uint32_t, 3>{a, b, c});
      }
    }
  }
  for (int child : node.children) append_node(m, child, W, out, all_normals, path, depth + 1);
}

}  // namespace

Mesh read_glb(const std::string& path) {
  const std::string bytes = read_whole_file(path);
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(ignore_image, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  if (!loader.LoadBinaryFromMemory(&model, &err, &warn, reinterpret_cast<const unsigned char*>(bytes.data()),
                                   static_cast<unsigned int>(bytes.size())))
    throw IoError(path, err.empty() ? std::string("not a glTF binary") : err);
  std::vector<int> roots;
  if (model.defaultScene >= 0 && size_t(model.defaultScene) < model.scenes.size()) roots = model.scenes[size_t(model.defaultScene)].nodes;
  else if (!model.scenes.empty()) roots = model.scenes.front().nodes;
  else {
    std::vector<bool> child(model.nodes.size(), false);
    for (const auto& n : model.nodes)
      for (int c : n.children)
        if (c >= 0 && size_t(c) < child.size()) child[size_t(c)] = true;
    for (size_t i = 0; i < child.size(); ++i)
      if (!child[i]) roots.push_back(int(i));
  }
  Mesh out;
  bool all_normals = true;
  for (int r : roots) append_node(model, r, Eigen::Matrix4d::Identity(), out, all_normals, path, 0);
  if (!all_normals) out.normals.clear();
  if (out.triangles.empty()) throw IoError(path, "no triangles");
  return out;
}

Mesh read_mesh(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".glb") return read_glb(path);
  if (ext == ".stl") return read_stl(path);
  if (ext == ".ply") return read_ply(path);
  if (ext == ".obj") return read_obj(path);
  throw ArgumentError(path + ": unknown mesh file extension '" + ext + "' for reading (expected .stl, .ply, .obj or .glb)");
}

void write_mesh(const Mesh& mesh, const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".stl") return write_stl(mesh, path);
  if (ext == ".ply") return write_ply(mesh, path);
  if (ext == ".glb") return write_glb(mesh, path, std::filesystem::path(path).stem().string());
  throw ArgumentError(path + ": unknown mesh file extension '" + ext + "' for writing (expected .stl, .ply or .glb)");
}

}  // namespace og
