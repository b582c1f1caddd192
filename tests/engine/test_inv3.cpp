#include <gtest/gtest.h>
#include <zlib.h>

#include <filesystem>
#include <fstream>

#include "engine/error.h"
#include "engine/plist.h"
#include "engine/volume_io.h"
#include "test_support.h"

namespace fs = std::filesystem;

namespace {

std::string temp_path(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / "og_inv3";
  fs::create_directories(dir);
  return (dir / name).string();
}

// A tar header for a regular file (ustar), with a valid checksum.
std::string tar_header(const std::string& name, size_t size) {
  std::string h(512, '\0');
  h.replace(0, name.size(), name);
  std::snprintf(&h[100], 8, "%07o", 0644);
  std::snprintf(&h[108], 8, "%07o", 0);
  std::snprintf(&h[116], 8, "%07o", 0);
  std::snprintf(&h[124], 12, "%011zo", size);
  std::snprintf(&h[136], 12, "%011o", 0);
  h[156] = '0';
  h.replace(257, 6, std::string("ustar\0", 6));
  h.replace(263, 2, "00");
  unsigned sum = 0;
  for (int i = 0; i < 512; ++i) sum += (i >= 148 && i < 156) ? unsigned(' ') : static_cast<unsigned char>(h[size_t(i)]);
  std::snprintf(&h[148], 8, "%06o", sum);
  h[155] = ' ';
  return h;
}

std::string tar_entry(const std::string& name, const std::string& data) {
  std::string e = tar_header(name, data.size()) + data;
  e.resize((e.size() + 511) / 512 * 512, '\0');
  return e;
}

void write_gz(const std::string& path, const std::string& bytes) {
  gzFile f = gzopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  ASSERT_EQ(gzwrite(f, bytes.data(), unsigned(bytes.size())), int(bytes.size()));
  gzclose(f);
}

std::string plist_for(int nz, int ny, int nx, const std::string& dtype = "int16") {
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<plist version=\"1.0\"><dict>"
         "<key>matrix</key><dict><key>dtype</key><string>" + dtype + "</string><key>filename</key><string>matrix.dat</string>"
         "<key>shape</key><array><integer>" + std::to_string(nz) + "</integer><integer>" + std::to_string(ny) +
         "</integer><integer>" + std::to_string(nx) + "</integer></array></dict>"
         "<key>modality</key><string>CT</string><key>orientation</key><integer>1</integer>"
         "<key>spacing</key><array><real>0.5</real><real>0.75</real><real>2.0</real></array></dict></plist>\n";
}

std::string small_matrix(int n) {
  std::string m;
  for (int i = 0; i < n; ++i) {
    const int16_t v = int16_t(i * 7 - 100);
    m += char(uint16_t(v) & 0xFF);
    m += char(uint16_t(v) >> 8);
  }
  return m;
}

}  // namespace

TEST(Inv3, ReadsShapeSpacingAndLittleEndianVoxelsOfAHandMadeProject) {
  const std::string p = temp_path("small.inv3");
  write_gz(p, tar_entry("proj/main.plist", plist_for(2, 3, 4)) + tar_entry("proj/matrix.dat", small_matrix(24)) +
                  std::string(1024, '\0'));
  const og::Volume v = og::read_inv3(p);
  EXPECT_EQ(v.dims, (std::array<int, 3>{4, 3, 2}));
  EXPECT_DOUBLE_EQ(v.spacing_mm.x(), 0.5);
  EXPECT_DOUBLE_EQ(v.spacing_mm.y(), 0.75);
  EXPECT_DOUBLE_EQ(v.spacing_mm.z(), 2.0);
  EXPECT_EQ(v.at(0, 0, 0), -100);
  EXPECT_EQ(v.at(3, 2, 1), int16_t(23 * 7 - 100));  // C order [slice][row][column]
  EXPECT_EQ(v.modality, "CT");
  // Row index runs anterior (-y in LPS); a voxel one row further is 0.75 mm more anterior.
  EXPECT_NEAR((v.position_mm(0, 1, 0) - v.position_mm(0, 0, 0)).y(), -0.75, 1e-12);
}

TEST(Inv3, MatrixBeforePlistInTheArchiveStillReads) {
  const std::string p = temp_path("reordered.inv3");
  write_gz(p, tar_entry("proj/matrix.dat", small_matrix(24)) + tar_entry("proj/main.plist", plist_for(2, 3, 4)) +
                  std::string(1024, '\0'));
  EXPECT_EQ(og::read_inv3(p).at(1, 0, 0), -93);
}

namespace {
void expect_io_error(const std::string& path, const std::string& word) {
  try {
    og::read_inv3(path);
    ADD_FAILURE() << "no error for " << path;
  } catch (const og::IoError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_NE(msg.find(word), std::string::npos) << msg;
  }
}
}  // namespace

TEST(Inv3, BadProjectsGetAnErrorNamingFileAndProblem) {
  const std::string plist = plist_for(2, 3, 4);
  const std::string good = tar_entry("p/main.plist", plist) + tar_entry("p/matrix.dat", small_matrix(24)) + std::string(1024, '\0');

  expect_io_error(temp_path("missing.inv3"), "cannot open");

  const std::string truncated = temp_path("truncated.inv3");
  write_gz(truncated, good.substr(0, 1200));
  expect_io_error(truncated, "truncated");

  const std::string short_matrix = temp_path("short_matrix.inv3");
  write_gz(short_matrix, tar_entry("p/main.plist", plist) + tar_entry("p/matrix.dat", small_matrix(20)) + std::string(1024, '\0'));
  expect_io_error(short_matrix, "bytes");

  const std::string no_plist = temp_path("no_plist.inv3");
  write_gz(no_plist, tar_entry("p/matrix.dat", small_matrix(24)) + std::string(1024, '\0'));
  expect_io_error(no_plist, "main.plist");

  const std::string bad_plist = temp_path("bad_plist.inv3");
  write_gz(bad_plist, tar_entry("p/main.plist", plist.substr(0, plist.size() / 2)) + std::string(1024, '\0'));
  expect_io_error(bad_plist, "malformed");

  const std::string bad_dtype = temp_path("float.inv3");
  write_gz(bad_dtype, tar_entry("p/main.plist", plist_for(2, 3, 4, "float64")) + tar_entry("p/matrix.dat", small_matrix(24)) +
                          std::string(1024, '\0'));
  expect_io_error(bad_dtype, "dtype");

  const std::string not_gzip = temp_path("text.inv3");
  std::ofstream(not_gzip) << "hello, I am not a project";
  expect_io_error(not_gzip, "not an InVesalius project");

  // A flipped byte in a tar header fails its checksum.
  std::string corrupt = good;
  corrupt[10] ^= 0x20;
  const std::string corrupt_path = temp_path("corrupt_header.inv3");
  write_gz(corrupt_path, corrupt);
  expect_io_error(corrupt_path, "checksum");

  // Corrupt compressed bytes in the middle of the gzip stream.
  const std::string gz_corrupt = temp_path("corrupt_gzip.inv3");
  {
    write_gz(gz_corrupt, good);
    std::fstream f(gz_corrupt, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(40);
    f.write("\xff\xff\xff\xff\xff\xff", 6);
  }
  expect_io_error(gz_corrupt, gz_corrupt);
}

TEST(Inv3OnSample, CraniumLoadsWithTheDocumentedShapeSpacingAndHuRange) {
  OG_REQUIRE_SAMPLE(path);
  const og::Volume v = og::read_inv3(path);
  EXPECT_EQ(v.dims, (std::array<int, 3>{256, 256, 108}));
  EXPECT_NEAR(v.spacing_mm.x(), 0.957, 5e-4);
  EXPECT_NEAR(v.spacing_mm.y(), 0.957, 5e-4);
  EXPECT_DOUBLE_EQ(v.spacing_mm.z(), 1.5);
  // numpy on matrix.dat gives -1024 .. 2986 HU (the plist's stale scalar_range says 3033).
  const auto range = v.value_range();
  EXPECT_EQ(range[0], -1024);
  EXPECT_EQ(range[1], 2986);
  EXPECT_EQ(v.modality, "CT");
}

TEST(Plist, ParsesNestedValuesEntitiesAndBooleans) {
  const og::PlistValue v = og::parse_xml_plist(
      "<?xml version=\"1.0\"?><!DOCTYPE plist><plist version=\"1.0\"><dict><key>a &amp; b</key><array><integer>-3</integer>"
      "<real>2.5e1</real><true/><string>M&#225;scara</string></array><key>empty</key><dict/></dict></plist>");
  const og::PlistValue* a = v.find("a & b");
  ASSERT_NE(a, nullptr);
  const auto& arr = std::get<og::PlistArray>(a->v);
  ASSERT_EQ(arr.size(), 4u);
  EXPECT_EQ(std::get<long long>(arr[0].v), -3);
  EXPECT_DOUBLE_EQ(arr[1].number(), 25.0);
  EXPECT_TRUE(std::get<bool>(arr[2].v));
  EXPECT_EQ(std::get<std::string>(arr[3].v), "M\xc3\xa1scara");
  EXPECT_TRUE(v.find("empty")->is_dict());
}

TEST(Plist, MalformedDocumentsThrowWithTheirOffset) {
  for (const char* bad : {"", "<plist>", "<plist><dict><key>a</key></dict></plist>", "<plist><integer>1x</integer></plist>",
                          "<plist><string>a &bogus; b</string></plist>", "<plist><weird/></plist>",
                          "<plist><array><integer>1</integer></plist>"}) {
    EXPECT_THROW(og::parse_xml_plist(bad), std::invalid_argument) << bad;
  }
  std::string deep = "<plist>";
  for (int i = 0; i < 100; ++i) deep += "<array>";
  EXPECT_THROW(og::parse_xml_plist(deep), std::invalid_argument);
}
