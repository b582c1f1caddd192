// PLY files: ASCII and binary (either byte order) read, binary little-endian written.
// Readers load the whole file first and check every count against the bytes there; writers build
// the file in memory and write it atomically (engine/file_io.h).
#include "engine/mesh_io.h"

#include "mesh_io_internal.h"

namespace og {
using namespace mesh_io;
namespace {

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


}  // namespace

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


}  // namespace og
