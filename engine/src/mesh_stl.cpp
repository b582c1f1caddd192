// STL files: binary and ASCII, read (identical corners welded) and binary written.
// Readers load the whole file first and check every count against the bytes there; writers build
// the file in memory and write it atomically (engine/file_io.h).
#include "engine/mesh_io.h"

#include "mesh_io_internal.h"

namespace og {
using namespace mesh_io;
namespace {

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


}  // namespace og
