// Mesh file readers and writers: round trips, hand-written files of every supported flavour, and
// every kind of malformed input (which must throw og::IoError naming the file, never crash).
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "engine/error.h"
#include "engine/mesh.h"
#include "engine/mesh_io.h"
#include "engine/mesh_ops.h"
#include "test_support.h"

// tinygltf's own loader reads our GLB back. Its implementation is compiled into og_engine (with
// the same two macros), so only the declarations are included here.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wconversion"
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#include <tiny_gltf.h>
#pragma GCC diagnostic pop

namespace fs = std::filesystem;

namespace {

using og::test::read_bytes;
using og::test::TempFolder;
using og::test::unit_cube;
using og::test::write_bytes;

template <typename T>
void put_le(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(b, b + sizeof(T));
  out.append(b, sizeof(T));
}

template <typename T>
void put_be(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if constexpr (std::endian::native == std::endian::little) std::reverse(b, b + sizeof(T));
  out.append(b, sizeof(T));
}

/// Expects `statement` to throw og::IoError whose what() begins with "<expected_path>: ".
#define EXPECT_IO_ERROR_NAMING(statement, expected_path)                                  \
  do {                                                                                   \
    const std::string og_expected_path_ = (expected_path);                               \
    try {                                                                                \
      statement;                                                                         \
      ADD_FAILURE() << "expected og::IoError from " #statement;                          \
    } catch (const og::IoError& og_error_) {                                             \
      EXPECT_EQ(std::string(og_error_.what()).rfind(og_expected_path_ + ": ", 0), 0u)    \
          << og_error_.what();                                                           \
      EXPECT_EQ(og_error_.path(), og_expected_path_);                                    \
    } catch (const std::exception& og_error_) {                                          \
      ADD_FAILURE() << "expected og::IoError, got " << og_error_.what();                 \
    }                                                                                    \
  } while (0)

/// Binary STL bytes with the given header text and facets (each 9 floats).
std::string binary_stl(const std::string& header_text, const std::vector<std::array<float, 9>>& facets,
                       uint32_t stated_count) {
  std::string out = header_text;
  out.resize(80, ' ');
  put_le(out, stated_count);
  for (const auto& f : facets) {
    for (int i = 0; i < 3; ++i) put_le(out, 0.0f);
    for (float v : f) put_le(out, v);
    put_le(out, uint16_t(0));
  }
  return out;
}

// --------------------------------------------------------------------------------------------
// STL

TEST(StlIo, BinaryRoundTripKeepsPositionsExactlyAndWeldsToTheOriginalVertexCount) {
  TempFolder dir;
  og::Mesh sphere = og::make_icosphere(3, 37.123f);
  for (auto& p : sphere.positions_mm) p += Eigen::Vector3f(-101.7f, 12.3f, 1e3f);
  const std::string path = dir.file("sphere.stl");
  og::write_stl(sphere, path);
  EXPECT_EQ(fs::file_size(path), 84u + 50u * sphere.triangle_count());

  const og::Mesh back = og::read_stl(path);
  ASSERT_EQ(back.triangle_count(), sphere.triangle_count());
  EXPECT_EQ(back.vertex_count(), sphere.vertex_count());
  for (size_t t = 0; t < back.triangle_count(); ++t)
    for (size_t c = 0; c < 3; ++c)
      ASSERT_EQ(back.positions_mm[back.triangles[t][c]], sphere.positions_mm[sphere.triangles[t][c]]);
  EXPECT_TRUE(og::mesh_topology(back).watertight());
}

TEST(StlIo, BinaryWriterStoresUnitOutwardFacetNormalsAndAHeaderThatIsNotSolid) {
  TempFolder dir;
  const std::string path = dir.file("cube.stl");
  og::write_stl(unit_cube(), path);
  const std::string bytes = read_bytes(path);
  ASSERT_EQ(bytes.size(), 84u + 12u * 50u);
  EXPECT_NE(bytes.rfind("solid", 0), 0u);
  const og::Mesh cube = unit_cube();
  for (size_t f = 0; f < 12; ++f) {
    float n[3];
    std::memcpy(n, bytes.data() + 84 + 50 * f, 12);
    const Eigen::Vector3f normal(n[0], n[1], n[2]);
    EXPECT_NEAR(normal.norm(), 1.0f, 1e-6f);
    Eigen::Vector3f centre = Eigen::Vector3f::Zero();
    for (uint32_t i : cube.triangles[f]) centre += cube.positions_mm[i] / 3.0f;
    EXPECT_GT(normal.dot(centre - Eigen::Vector3f(0.5f, 0.5f, 0.5f)), 0.0f) << "facet " << f;
  }
}

TEST(StlIo, BinaryFileWhoseHeaderStartsWithSolidIsReadAsBinary) {
  TempFolder dir;
  const std::string path = dir.file("solid_header.stl");
  write_bytes(path, binary_stl("solid exported by some CAD tool", {{0, 0, 0, 1, 0, 0, 0, 1, 0}, {1, 0, 0, 1, 1, 0, 0, 1, 0}}, 2));
  const og::Mesh m = og::read_stl(path);
  EXPECT_EQ(m.triangle_count(), 2u);
  EXPECT_EQ(m.vertex_count(), 4u);
}

TEST(StlIo, AsciiFileIsParsedAndCoincidentCornersAreWelded) {
  TempFolder dir;
  const std::string path = dir.file("square.stl");
  write_bytes(path,
              "solid square made by hand\n"
              "  facet normal 0 0 1\n"
              "    outer loop\n"
              "      vertex 0 0 0\n"
              "      vertex 1.5e1 0 0\n"
              "      vertex 0 10 -0\n"
              "    endloop\n"
              "  endfacet\n"
              "\tFACET NORMAL 0.0 0.0 1.0\r\n"
              "    OUTER LOOP\r\n"
              "      VERTEX 15 0 0\r\n"
              "      VERTEX +15.0 10 0\r\n"
              "      VERTEX 0 10 0\r\n"
              "    ENDLOOP\r\n"
              "  ENDFACET\r\n"
              "endsolid square made by hand\n");
  const og::Mesh m = og::read_stl(path);
  ASSERT_EQ(m.triangle_count(), 2u);
  ASSERT_EQ(m.vertex_count(), 4u);  // -0 and 0 are the same point
  EXPECT_EQ(m.positions_mm[m.triangles[0][1]], Eigen::Vector3f(15, 0, 0));
  EXPECT_EQ(m.triangles[0][1], m.triangles[1][0]);
  EXPECT_EQ(m.triangles[0][2], m.triangles[1][2]);
  EXPECT_NEAR(og::mesh_area_mm2(m), 150.0, 1e-9);
}

TEST(StlIo, AsciiFileWithSeveralSolidsAndNoFacetsIsAccepted) {
  TempFolder dir;
  const std::string path = dir.file("empty_solids.stl");
  write_bytes(path, "solid a\nendsolid a\nsolid\nendsolid\n");
  EXPECT_TRUE(og::read_stl(path).empty());
}

TEST(StlIo, AsciiBadNumberThrowsNamingTheFileAndLine) {
  TempFolder dir;
  const std::string path = dir.file("bad_number.stl");
  write_bytes(path, "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0x 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n");
  EXPECT_IO_ERROR_NAMING(og::read_stl(path), path);
  try {
    og::read_stl(path);
  } catch (const og::IoError& e) {
    EXPECT_NE(std::string(e.what()).find("line 5"), std::string::npos) << e.what();
  }
}

TEST(StlIo, AsciiGarbageAndMissingEndsolidAndNanThrow) {
  TempFolder dir;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"garbage.stl", "solid x\nthis is not an stl file\n"},
      {"no_endsolid.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"},
      {"four_vertices.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nvertex 1 1 0\nendloop\nendfacet\nendsolid\n"},
      {"nan.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex nan 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid\n"},
      {"inf.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 inf 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid\n"},
      {"trailing.stl", "solid x\nendsolid x\nrubbish\n"},
      {"not_stl.stl", "hello world, this is plain text that is not an STL file at all, no no no no no no\n"},
  };
  for (const auto& [name, text] : cases) {
    const std::string path = dir.file(name);
    write_bytes(path, text);
    EXPECT_IO_ERROR_NAMING(og::read_stl(path), path);
  }
}

TEST(StlIo, TruncatedOrMiscountedBinaryThrows) {
  TempFolder dir;
  const std::vector<std::array<float, 9>> two = {{0, 0, 0, 1, 0, 0, 0, 1, 0}, {1, 0, 0, 1, 1, 0, 0, 1, 0}};
  const std::string full = binary_stl("binary", two, 2);

  const std::string truncated = dir.file("truncated.stl");
  write_bytes(truncated, full.substr(0, full.size() - 7));
  EXPECT_IO_ERROR_NAMING(og::read_stl(truncated), truncated);

  const std::string header_only = dir.file("short.stl");
  write_bytes(header_only, full.substr(0, 50));
  EXPECT_IO_ERROR_NAMING(og::read_stl(header_only), header_only);

  const std::string lying = dir.file("lying_count.stl");  // claims 4 billion facets
  write_bytes(lying, binary_stl("binary", two, 0xFFFFFFFFu));
  EXPECT_IO_ERROR_NAMING(og::read_stl(lying), lying);

  const std::string mismatch = dir.file("mismatch.stl");
  write_bytes(mismatch, binary_stl("binary", two, 3));
  EXPECT_IO_ERROR_NAMING(og::read_stl(mismatch), mismatch);

  const std::string nan = dir.file("nan.stl");
  write_bytes(nan, binary_stl("binary", {{0, 0, 0, std::numeric_limits<float>::quiet_NaN(), 0, 0, 0, 1, 0}}, 1));
  EXPECT_IO_ERROR_NAMING(og::read_stl(nan), nan);
}

TEST(StlIo, MissingOrEmptyFileThrows) {
  TempFolder dir;
  const std::string missing = dir.file("does_not_exist.stl");
  EXPECT_IO_ERROR_NAMING(og::read_stl(missing), missing);
  const std::string empty = dir.file("empty.stl");
  write_bytes(empty, "");
  EXPECT_IO_ERROR_NAMING(og::read_stl(empty), empty);
  EXPECT_IO_ERROR_NAMING(og::read_stl(dir.path().string()), dir.path().string());
}

// --------------------------------------------------------------------------------------------
// PLY

TEST(PlyIo, AsciiWithUnknownPropertiesAndElementsAndAQuadIsRead) {
  TempFolder dir;
  const std::string path = dir.file("quad.ply");
  write_bytes(path,
              "ply\n"
              "format ascii 1.0\n"
              "comment made by hand; end_header in a comment must not end the header\n"
              "element vertex 4\n"
              "property float x\n"
              "property uchar red\n"
              "property float y\n"
              "property float z\n"
              "property list uchar int neighbours\n"
              "property double quality\n"
              "element face 1\n"
              "property list uchar int vertex_indices\n"
              "property int flags\n"
              "element edge 2\n"
              "property int vertex1\n"
              "property int vertex2\n"
              "end_header\n"
              "0 255 0 0 2 1 3 0.5\n"
              "1 0 0 0 0 1e-3\n"
              "1 7 1 0 1 0 -2\n"
              "0 1 1 0 3 0 1 2 4.25\n"
              "4 0 1 2 3 99\n"
              "0 1\n"
              "1 2\n");
  const og::Mesh m = og::read_ply(path);
  ASSERT_EQ(m.vertex_count(), 4u);
  ASSERT_EQ(m.triangle_count(), 2u);
  EXPECT_TRUE(m.normals.empty());
  EXPECT_EQ(m.positions_mm[2], Eigen::Vector3f(1, 1, 0));
  EXPECT_EQ(m.triangles[0], (std::array<uint32_t, 3>{0, 1, 2}));
  EXPECT_EQ(m.triangles[1], (std::array<uint32_t, 3>{0, 2, 3}));
  EXPECT_NEAR(og::mesh_area_mm2(m), 1.0, 1e-12);
}

/// A tetrahedron as PLY binary: double coordinates, float normals, an unknown list property and an
/// unknown short in the vertex element, ushort-counted uint index lists, an unknown trailing float.
std::string binary_tetra_ply(bool big_endian) {
  std::string out = std::string("ply\nformat ") + (big_endian ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\n"
                    "element vertex 4\n"
                    "property double x\nproperty double y\nproperty double z\n"
                    "property list uint8 float32 junk\n"
                    "property float nx\nproperty float ny\nproperty float nz\n"
                    "property short label\n"
                    "element face 4\n"
                    "property list ushort uint vertex_indices\n"
                    "property float weight\n"
                    "end_header\n";
  auto put = [&](auto v) { big_endian ? put_be(out, v) : put_le(out, v); };
  const double pos[4][3] = {{0, 0, 0}, {10, 0, 0}, {0, 10, 0}, {0, 0, 10}};
  for (int v = 0; v < 4; ++v) {
    for (double c : pos[v]) put(c);
    put(uint8_t(v));  // v junk floats
    for (int k = 0; k < v; ++k) put(float(k) * 1.5f);
    const Eigen::Vector3f n = (Eigen::Vector3f(float(pos[v][0]), float(pos[v][1]), float(pos[v][2])) -
                               Eigen::Vector3f(2.5f, 2.5f, 2.5f)).normalized();
    put(n.x());
    put(n.y());
    put(n.z());
    put(int16_t(-v));
  }
  const uint32_t faces[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  for (const auto& f : faces) {
    put(uint16_t(3));
    for (uint32_t i : f) put(i);
    put(0.25f);
  }
  return out;
}

void expect_tetra(const og::Mesh& m) {
  ASSERT_EQ(m.vertex_count(), 4u);
  ASSERT_EQ(m.triangle_count(), 4u);
  ASSERT_EQ(m.normals.size(), 4u);
  EXPECT_EQ(m.positions_mm[1], Eigen::Vector3f(10, 0, 0));
  EXPECT_EQ(m.positions_mm[3], Eigen::Vector3f(0, 0, 10));
  EXPECT_NEAR(m.normals[0].dot(Eigen::Vector3f(-1, -1, -1).normalized()), 1.0f, 1e-5f);
  EXPECT_EQ(m.triangles[3], (std::array<uint32_t, 3>{1, 2, 3}));
  EXPECT_TRUE(og::mesh_topology(m).watertight());
  EXPECT_NEAR(og::mesh_signed_volume_mm3(m), 1000.0 / 6.0, 1e-9);
}

TEST(PlyIo, BinaryLittleEndianWithUnknownPropertiesOfEveryKindIsRead) {
  TempFolder dir;
  const std::string path = dir.file("tetra_le.ply");
  write_bytes(path, binary_tetra_ply(false));
  expect_tetra(og::read_ply(path));
}

TEST(PlyIo, BinaryBigEndianWithUnknownPropertiesOfEveryKindIsRead) {
  TempFolder dir;
  const std::string path = dir.file("tetra_be.ply");
  write_bytes(path, binary_tetra_ply(true));
  expect_tetra(og::read_ply(path));
}

TEST(PlyIo, WriterRoundTripKeepsPositionsNormalsAndTriangles) {
  TempFolder dir;
  og::Mesh sphere = og::make_icosphere(2, 12.5f);
  og::compute_vertex_normals(sphere);
  const std::string path = dir.file("sphere.ply");
  og::write_ply(sphere, path);
  EXPECT_EQ(read_bytes(path).find("format binary_little_endian 1.0\n"), 4u);
  const og::Mesh back = og::read_ply(path);
  EXPECT_EQ(back.positions_mm, sphere.positions_mm);
  EXPECT_EQ(back.triangles, sphere.triangles);
  ASSERT_EQ(back.normals.size(), sphere.normals.size());
  for (size_t i = 0; i < back.normals.size(); ++i) EXPECT_NEAR((back.normals[i] - sphere.normals[i]).norm(), 0.0f, 1e-6f);

  og::Mesh cube = unit_cube();  // no normals: none written, none read
  og::write_ply(cube, path);
  const og::Mesh cube_back = og::read_ply(path);
  EXPECT_TRUE(cube_back.normals.empty());
  EXPECT_EQ(cube_back.triangles, cube.triangles);
}

TEST(PlyIo, MalformedFilesThrowNamingTheFile) {
  TempFolder dir;
  const std::string good_header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"no_magic.ply", "plx\nformat ascii 1.0\nend_header\n"},
      {"no_format.ply", "ply\nelement vertex 0\nproperty float x\nend_header\n"},
      {"bad_format.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n"},
      {"bad_type.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n0\n"},
      {"bad_keyword.ply", "ply\nformat ascii 1.0\nelemental vertex 1\nend_header\n"},
      {"no_end_header.ply", "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n"},
      {"no_xyz.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n"},
      {"no_vertex.ply", "ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n"},
      {"index_out_of_range.ply", good_header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"},
      {"negative_index.ply", good_header + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"},
      {"two_corners.ply", good_header + "0 0 0\n1 0 0\n0 1 0\n2 0 1\n"},
      {"bad_number.ply", good_header + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n"},
      {"nan.ply", good_header + "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"},
      {"truncated_ascii.ply", good_header + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n"},
      {"extra_data.ply", good_header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n7\n"},
      {"huge_count.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\n"
                         "property float y\nproperty float z\nend_header\n0123456789ab"},
      {"huge_list.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\n"
                        "property float y\nproperty float z\nelement face 1\nproperty list uint uint vertex_indices\n"
                        "end_header\n" + std::string(12, '\0') + std::string("\xff\xff\xff\x7f", 4) + std::string(8, '\0')},
  };
  for (const auto& [name, text] : cases) {
    const std::string path = dir.file(name);
    write_bytes(path, text);
    EXPECT_IO_ERROR_NAMING(og::read_ply(path), path);
  }
  // Truncated binary: the last face loses its final index.
  const std::string truncated = dir.file("truncated_binary.ply");
  const std::string tetra = binary_tetra_ply(false);
  write_bytes(truncated, tetra.substr(0, tetra.size() - 6));
  EXPECT_IO_ERROR_NAMING(og::read_ply(truncated), truncated);
  const std::string missing = dir.file("missing.ply");
  EXPECT_IO_ERROR_NAMING(og::read_ply(missing), missing);
}

// --------------------------------------------------------------------------------------------
// OBJ

TEST(ObjIo, QuadsAreFannedAndNegativeAndSlashedIndicesResolve) {
  TempFolder dir;
  const std::string path = dir.file("cube.obj");
  // A unit cube as 6 quads, mixing every face-vertex form and relative indices.
  write_bytes(path,
              "# unit cube\n"
              "mtllib cube.mtl\n"
              "o cube\n"
              "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
              "v 0 0 1\nv 1 0 1\nv 0 1 1\nv 1 1 1 1.0\n"
              "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
              "vn 0 0 1\n"
              "g sides\n"
              "usemtl bone\n"
              "s off\n"
              "f 1 3 4 2\n"
              "f 5/1 6/2 8/3 7/4\n"
              "f -8//1 -7//1 -3//1 -4//1\n"
              "f 2/2/1 4/3/1 8/4/1 6/1/1   # trailing comment\n"
              "f -6 -2 -1 -5\n"
              "f 1 5 7 3\r\n");
  const og::Mesh m = og::read_obj(path);
  ASSERT_EQ(m.vertex_count(), 8u);
  ASSERT_EQ(m.triangle_count(), 12u);
  EXPECT_TRUE(m.normals.empty());  // only some corners have normals: ambiguous
  EXPECT_EQ(m.triangles[0], (std::array<uint32_t, 3>{0, 2, 3}));
  EXPECT_EQ(m.triangles[1], (std::array<uint32_t, 3>{0, 3, 1}));
  EXPECT_EQ(m.triangles[4], (std::array<uint32_t, 3>{0, 1, 5}));  // -8 -7 -3 -4 → 1 2 6 5
  EXPECT_EQ(m.positions_mm[7], Eigen::Vector3f(1, 1, 1));
  const og::MeshTopology topo = og::mesh_topology(m);
  EXPECT_TRUE(topo.watertight());
  EXPECT_NEAR(og::mesh_signed_volume_mm3(m), 1.0, 1e-12);
  EXPECT_NEAR(og::mesh_area_mm2(m), 6.0, 1e-12);
}

TEST(ObjIo, NormalsAreKeptOnlyWhenEachVertexHasExactlyOne) {
  TempFolder dir;
  const std::string unambiguous = dir.file("unambiguous.obj");
  write_bytes(unambiguous,
              "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
              "vn 0 0 2\nvn 0 0 1\nvt 0.5 0.5\n"
              "f 1//1 2//1 3//2\n"
              "f 2/1/1 4//2 3/1/2\n");
  const og::Mesh a = og::read_obj(unambiguous);
  ASSERT_EQ(a.normals.size(), 4u);
  for (const auto& n : a.normals) EXPECT_EQ(n, Eigen::Vector3f(0, 0, 1));  // vn 0 0 2 normalised

  const std::string ambiguous = dir.file("ambiguous.obj");
  write_bytes(ambiguous,
              "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
              "vn 0 0 1\nvn 1 0 0\n"
              "f 1//1 2//1 3//1\n"
              "f 2//2 4//2 3//2\n");
  const og::Mesh b = og::read_obj(ambiguous);
  EXPECT_EQ(b.triangle_count(), 2u);
  EXPECT_TRUE(b.normals.empty());
}

TEST(ObjIo, MalformedFilesThrowNamingTheFile) {
  TempFolder dir;
  const std::string verts = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"index_out_of_range.obj", verts + "f 1 2 4\n"},
      {"negative_out_of_range.obj", verts + "f -1 -2 -4\n"},
      {"index_zero.obj", verts + "f 0 1 2\n"},
      {"normal_out_of_range.obj", verts + "vn 0 0 1\nf 1//1 2//2 3//1\n"},
      {"bad_index.obj", verts + "f 1 2 three\n"},
      {"bad_number.obj", "v 0 0 0\nv 1 0 0\nv 0 1.0.0 0\nf 1 2 3\n"},
      {"too_few_numbers.obj", "v 0 0\n"},
      {"nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"},
      {"two_corners.obj", verts + "f 1 2\n"},
      {"too_many_slashes.obj", verts + "f 1/1/1/1 2 3\n"},
      {"not_obj.obj", "just some words\nwith nothing in them\n"},
  };
  for (const auto& [name, text] : cases) {
    const std::string path = dir.file(name);
    write_bytes(path, text);
    EXPECT_IO_ERROR_NAMING(og::read_obj(path), path);
  }
  const std::string missing = dir.file("missing.obj");
  EXPECT_IO_ERROR_NAMING(og::read_obj(missing), missing);
}

// --------------------------------------------------------------------------------------------
// GLB

TEST(GlbIo, WrittenFileParsesWithTinygltfWithBoundsScaleAndData) {
  TempFolder dir;
  og::Mesh sphere = og::make_icosphere(2, 20.0f);
  for (auto& p : sphere.positions_mm) p += Eigen::Vector3f(100, -50, 7);
  og::compute_vertex_normals(sphere);
  const std::string path = dir.file("sphere.glb");
  og::write_glb(sphere, path, "femur_left");

  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, path)) << err;
  EXPECT_TRUE(err.empty()) << err;
  EXPECT_EQ(model.asset.version, "2.0");
  EXPECT_EQ(model.asset.generator, "OrthoGuide");
  ASSERT_EQ(model.buffers.size(), 1u);
  ASSERT_EQ(model.meshes.size(), 1u);
  ASSERT_EQ(model.nodes.size(), 1u);
  const tinygltf::Node& node = model.nodes[0];
  EXPECT_EQ(node.name, "femur_left");
  EXPECT_EQ(node.mesh, 0);
  EXPECT_EQ(node.scale, (std::vector<double>{0.001, 0.001, 0.001}));
  EXPECT_EQ(model.meshes[0].name, "femur_left");
  ASSERT_EQ(model.meshes[0].primitives.size(), 1u);
  const tinygltf::Primitive& prim = model.meshes[0].primitives[0];
  EXPECT_EQ(prim.mode, TINYGLTF_MODE_TRIANGLES);

  const tinygltf::Accessor& pos = model.accessors[size_t(prim.attributes.at("POSITION"))];
  EXPECT_EQ(pos.count, sphere.vertex_count());
  EXPECT_EQ(pos.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  EXPECT_EQ(pos.type, TINYGLTF_TYPE_VEC3);
  Eigen::Vector3f lo = sphere.positions_mm[0], hi = sphere.positions_mm[0];
  for (const auto& p : sphere.positions_mm) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  ASSERT_EQ(pos.minValues.size(), 3u);
  ASSERT_EQ(pos.maxValues.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(pos.minValues[size_t(i)], double(lo[i]));
    EXPECT_EQ(pos.maxValues[size_t(i)], double(hi[i]));
  }
  ASSERT_TRUE(prim.attributes.count("NORMAL"));
  const tinygltf::Accessor& nrm = model.accessors[size_t(prim.attributes.at("NORMAL"))];
  EXPECT_EQ(nrm.count, sphere.vertex_count());

  const tinygltf::Accessor& idx = model.accessors[size_t(prim.indices)];
  EXPECT_EQ(idx.count, 3 * sphere.triangle_count());
  EXPECT_EQ(idx.componentType, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT);
  EXPECT_EQ(idx.type, TINYGLTF_TYPE_SCALAR);

  // The bytes behind the accessors are the mesh.
  auto bytes_of = [&](const tinygltf::Accessor& a) {
    const tinygltf::BufferView& v = model.bufferViews[size_t(a.bufferView)];
    return model.buffers[size_t(v.buffer)].data.data() + v.byteOffset + a.byteOffset;
  };
  std::vector<float> xyz(pos.count * 3);
  std::memcpy(xyz.data(), bytes_of(pos), pos.count * 12);
  for (size_t v = 0; v < pos.count; ++v)
    ASSERT_EQ(Eigen::Vector3f(xyz[3 * v], xyz[3 * v + 1], xyz[3 * v + 2]), sphere.positions_mm[v]) << v;
  std::vector<std::array<uint32_t, 3>> triangles(idx.count / 3);
  std::memcpy(triangles.data(), bytes_of(idx), idx.count * 4);
  EXPECT_EQ(triangles, sphere.triangles);
}

TEST(GlbIo, MeshWithoutNormalsHasNoNormalAttributeAndAnEmptyMeshHasANodeOnly) {
  TempFolder dir;
  const std::string path = dir.file("cube.glb");
  og::write_glb(unit_cube(), path);
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, path)) << err;
  ASSERT_EQ(model.meshes.size(), 1u);
  EXPECT_EQ(model.meshes[0].primitives[0].attributes.count("NORMAL"), 0u);
  EXPECT_EQ(model.nodes[0].name, "mesh");

  const std::string empty = dir.file("empty.glb");
  og::write_glb(og::Mesh{}, empty, "nothing");
  tinygltf::Model m2;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&m2, &err, &warn, empty)) << err;
  EXPECT_TRUE(m2.meshes.empty());
  ASSERT_EQ(m2.nodes.size(), 1u);
  EXPECT_EQ(m2.nodes[0].name, "nothing");
}

// --------------------------------------------------------------------------------------------
// Atomic writes and dispatch

TEST(MeshWrite, WritingIntoAMissingFolderThrowsAndLeavesNothingBehind) {
  TempFolder dir;
  for (const char* ext : {".stl", ".ply", ".glb"}) {
    const std::string p = (dir.path() / "no_such_folder" / (std::string("cube") + ext)).string();
    EXPECT_IO_ERROR_NAMING(og::write_mesh(unit_cube(), p), p);
  }
  EXPECT_FALSE(fs::exists(dir.path() / "no_such_folder"));
  EXPECT_TRUE(dir.entries().empty());
}

TEST(MeshWrite, OverwritingReplacesTheFileWholeAndLeavesNoTemporaryFiles) {
  TempFolder dir;
  const std::string path = dir.file("model.stl");
  og::write_stl(og::make_icosphere(3, 10.0f), path);  // 1280 facets
  const auto big = fs::file_size(path);
  fs::permissions(path, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  og::write_stl(unit_cube(), path);
  EXPECT_LT(fs::file_size(path), big);
  EXPECT_EQ(fs::file_size(path), 84u + 12u * 50u);
  EXPECT_EQ(og::read_stl(path).triangle_count(), 12u);
  EXPECT_EQ(fs::status(path).permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);  // mode kept
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"model.stl"});
}

// A read-only folder is tested once, for write_file_atomic itself (test_image.cpp), in a child
// process that drops root: every mesh writer goes through it.

TEST(MeshWrite, MeshWithAnOutOfRangeIndexIsRejectedBeforeWriting) {
  TempFolder dir;
  og::Mesh bad = unit_cube();
  bad.triangles[3][1] = 8;
  EXPECT_THROW(og::write_stl(bad, dir.file("bad.stl")), og::ArgumentError);
  EXPECT_THROW(og::write_glb(bad, dir.file("bad.glb")), og::ArgumentError);
  EXPECT_TRUE(dir.entries().empty());
}

TEST(MeshDispatch, ExtensionChoosesTheFormatCaseInsensitively) {
  TempFolder dir;
  const og::Mesh cube = unit_cube();
  for (const char* name : {"a.STL", "b.Ply", "c.glb", "d.stl"}) og::write_mesh(cube, dir.file(name));
  EXPECT_EQ(read_bytes(dir.file("b.Ply")).rfind("ply\n", 0), 0u);
  EXPECT_EQ(read_bytes(dir.file("c.glb")).rfind("glTF", 0), 0u);
  EXPECT_EQ(og::read_mesh(dir.file("a.STL")).triangle_count(), 12u);
  EXPECT_EQ(og::read_mesh(dir.file("b.Ply")).triangles, cube.triangles);
  write_bytes(dir.file("e.OBJ"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_EQ(og::read_mesh(dir.file("e.OBJ")).triangle_count(), 1u);

  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, dir.file("c.glb"))) << err;
  EXPECT_EQ(model.nodes[0].name, "c");  // named after the file
}

TEST(MeshDispatch, UnknownExtensionThrowsArgumentErrorNamingIt) {
  TempFolder dir;
  try {
    og::read_mesh(dir.file("model.xyz"));
    ADD_FAILURE() << "no throw";
  } catch (const og::ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find(".xyz"), std::string::npos) << e.what();
  }
  try {
    og::write_mesh(unit_cube(), dir.file("model.obj"));  // OBJ is read-only here
    ADD_FAILURE() << "no throw";
  } catch (const og::ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find(".obj"), std::string::npos) << e.what();
  }
  EXPECT_THROW(og::read_mesh(dir.file("no_extension")), og::ArgumentError);
  EXPECT_TRUE(dir.entries().empty());
}

}  // namespace
