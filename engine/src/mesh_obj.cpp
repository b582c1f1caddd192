// OBJ files: v, vn, f read (every index form; polygons fanned).
// Readers load the whole file first and check every count against the bytes there; writers build
// the file in memory and write it atomically (engine/file_io.h).
#include "engine/mesh_io.h"

#include "mesh_io_internal.h"

namespace og {
using namespace mesh_io;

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


}  // namespace og
