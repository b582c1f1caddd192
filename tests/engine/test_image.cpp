// RGBA8 images (PNG read/write, flipping, comparison) and the atomic file writer under them.
#include <gtest/gtest.h>
#include <grp.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zlib.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/file_io.h"
#include "engine/error.h"
#include "engine/image.h"
#include "test_support.h"

namespace fs = std::filesystem;

namespace {

using og::test::read_bytes;
using og::test::TempFolder;
using og::test::write_bytes;

/// Expects `statement` to throw og::IoError whose what() begins with "<path>: ", and returns the
/// message (empty when it did not throw).
#define EXPECT_IO_ERROR_NAMING(statement, expected_path, message_out)                      \
  do {                                                                                     \
    const std::string og_expected_path_ = (expected_path);                                 \
    try {                                                                                  \
      statement;                                                                           \
      ADD_FAILURE() << "expected og::IoError from " #statement;                            \
    } catch (const og::IoError& og_error_) {                                               \
      message_out = og_error_.what();                                                      \
      EXPECT_EQ(message_out.rfind(og_expected_path_ + ": ", 0), 0u) << message_out;        \
      EXPECT_EQ(og_error_.path(), og_expected_path_);                                      \
    }                                                                                      \
  } while (0)

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

og::Image make_image(int w, int h, uint8_t fill = 0) {
  og::Image im;
  im.width = w;
  im.height = h;
  im.rgba.assign(size_t(w) * size_t(h) * 4, fill);
  return im;
}

uint8_t* pixel(og::Image& im, int x, int y) { return im.rgba.data() + (size_t(y) * size_t(im.width) + size_t(x)) * 4; }
const uint8_t* pixel(const og::Image& im, int x, int y) {
  return im.rgba.data() + (size_t(y) * size_t(im.width) + size_t(x)) * 4;
}

void set_pixel(og::Image& im, int x, int y, uint8_t r, uint8_t g, uint8_t b, uint8_t a) {
  uint8_t* p = pixel(im, x, y);
  p[0] = r;
  p[1] = g;
  p[2] = b;
  p[3] = a;
}

std::vector<uint8_t> rgba_at(const og::Image& im, int x, int y) {
  const uint8_t* p = pixel(im, x, y);
  return {p[0], p[1], p[2], p[3]};
}

/// An image with every channel value and a different value per pixel, alpha included.
og::Image busy_image(int w, int h) {
  og::Image im = make_image(w, h);
  uint32_t s = 12345;
  for (auto& b : im.rgba) {
    s = s * 1103515245u + 12345u;
    b = uint8_t(s >> 24);
  }
  return im;
}

// A 1x1 8-bit RGB PNG of the colour #123456 (no alpha), made with Python's zlib and struct.
const uint8_t kOnePixelPng[] = {
    0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48, 0x44, 0x52, 0x00, 0x00,
    0x00, 0x01, 0x00, 0x00, 0x00, 0x01, 0x08, 0x02, 0x00, 0x00, 0x00, 0x90, 0x77, 0x53, 0xde, 0x00, 0x00, 0x00,
    0x0c, 0x49, 0x44, 0x41, 0x54, 0x78, 0xda, 0x63, 0x10, 0x32, 0x09, 0x03, 0x00, 0x00, 0xf8, 0x00, 0x9d, 0xf2,
    0x97, 0xf2, 0xd4, 0x00, 0x00, 0x00, 0x00, 0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82};

// A 2x1 16-bit greyscale PNG: 0x8000 and 0xffff.
const uint8_t kSixteenBitGreyPng[] = {
    0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a, 0x00, 0x00, 0x00, 0x0d, 0x49, 0x48, 0x44, 0x52, 0x00, 0x00,
    0x00, 0x02, 0x00, 0x00, 0x00, 0x01, 0x10, 0x00, 0x00, 0x00, 0x00, 0x81, 0xd9, 0xfc, 0x15, 0x00, 0x00, 0x00,
    0x0d, 0x49, 0x44, 0x41, 0x54, 0x78, 0xda, 0x63, 0x68, 0x60, 0xf8, 0xff, 0x1f, 0x00, 0x05, 0x02, 0x02, 0x7f,
    0xc9, 0x00, 0xd6, 0x75, 0x00, 0x00, 0x00, 0x00, 0x49, 0x45, 0x4e, 0x44, 0xae, 0x42, 0x60, 0x82};

template <size_t N>
std::string as_string(const uint8_t (&bytes)[N]) {
  return std::string(reinterpret_cast<const char*>(bytes), N);
}

uint32_t be32(const std::string& s, size_t at) {
  return uint32_t(uint8_t(s[at])) << 24 | uint32_t(uint8_t(s[at + 1])) << 16 | uint32_t(uint8_t(s[at + 2])) << 8 |
         uint32_t(uint8_t(s[at + 3]));
}

// --------------------------------------------------------------------------------------------
// PNG files

TEST(ImagePng, WriteThenReadIsExactForEveryChannelIncludingAlpha) {
  TempFolder dir;
  for (const auto& [w, h] : {std::pair{1, 1}, std::pair{37, 23}, std::pair{256, 3}}) {
    const og::Image im = busy_image(w, h);
    const std::string path = dir.file("busy_" + std::to_string(w) + "x" + std::to_string(h) + ".png");
    og::write_png(im, path);
    const og::Image back = og::read_png(path);
    EXPECT_EQ(back.width, w);
    EXPECT_EQ(back.height, h);
    EXPECT_EQ(back.rgba, im.rgba);
  }
}

TEST(ImagePng, WrittenFileIsAStandardRgba8PngThatZlibDecodesToThePixels) {
  // A 2x2 pattern, checked by reading the chunks and inflating IDAT with zlib, not with stb.
  TempFolder dir;
  og::Image im = make_image(2, 2);
  set_pixel(im, 0, 0, 255, 0, 0, 255);      // red
  set_pixel(im, 1, 0, 0, 255, 0, 255);      // green
  set_pixel(im, 0, 1, 0, 0, 255, 128);      // half-transparent blue
  set_pixel(im, 1, 1, 255, 255, 255, 0);    // transparent white
  const std::string path = dir.file("pattern.png");
  og::write_png(im, path);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"pattern.png"});
  EXPECT_EQ(fs::status(path).permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read | fs::perms::others_read);

  const std::string png = read_bytes(path);
  ASSERT_GE(png.size(), 8u + 25u + 12u);
  EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  ASSERT_EQ(png.substr(12, 4), "IHDR");
  EXPECT_EQ(be32(png, 16), 2u);                   // width
  EXPECT_EQ(be32(png, 20), 2u);                   // height
  EXPECT_EQ(uint8_t(png[24]), 8u);                // bit depth
  EXPECT_EQ(uint8_t(png[25]), 6u);                // colour type: RGBA
  EXPECT_EQ(uint8_t(png[28]), 0u);                // not interlaced
  std::string idat;
  bool saw_iend = false;
  for (size_t at = 8; at + 12 <= png.size();) {
    const uint32_t len = be32(png, at);
    ASSERT_LE(at + 12 + len, png.size());
    const std::string type = png.substr(at + 4, 4);
    const std::string data = png.substr(at + 8, len);
    const auto crc = uint32_t(crc32(crc32(0L, nullptr, 0), reinterpret_cast<const Bytef*>(png.data() + at + 4), uInt(len + 4)));
    EXPECT_EQ(crc, be32(png, at + 8 + len)) << type << " chunk CRC";
    if (type == "IDAT") idat += data;
    if (type == "IEND") saw_iend = true;
    at += 12 + len;
  }
  EXPECT_TRUE(saw_iend);
  std::vector<uint8_t> raw(2 * (1 + 2 * 4));
  uLongf raw_len = uLongf(raw.size());
  ASSERT_EQ(uncompress(raw.data(), &raw_len, reinterpret_cast<const Bytef*>(idat.data()), uLong(idat.size())), Z_OK);
  ASSERT_EQ(raw_len, raw.size());
  // Undo the PNG row filters (types 0-4) to get the pixels back.
  std::vector<uint8_t> pixels;
  std::vector<uint8_t> prev(8, 0);
  for (size_t row = 0; row < 2; ++row) {
    const uint8_t filter = raw[row * 9];
    std::vector<uint8_t> cur(raw.begin() + long(row * 9 + 1), raw.begin() + long(row * 9 + 9));
    for (size_t i = 0; i < 8; ++i) {
      const int a = i >= 4 ? cur[i - 4] : 0, b = prev[i], c = i >= 4 ? prev[i - 4] : 0;
      int pred = 0;
      switch (filter) {
        case 0: pred = 0; break;
        case 1: pred = a; break;
        case 2: pred = b; break;
        case 3: pred = (a + b) / 2; break;
        case 4: {
          const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
          pred = (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
          break;
        }
        default: FAIL() << "bad filter type " << int(filter);
      }
      cur[i] = uint8_t(cur[i] + pred);
    }
    pixels.insert(pixels.end(), cur.begin(), cur.end());
    prev = cur;
  }
  EXPECT_EQ(pixels, im.rgba);

  const og::Image back = og::read_png(path);
  EXPECT_EQ(rgba_at(back, 0, 0), (std::vector<uint8_t>{255, 0, 0, 255}));
  EXPECT_EQ(rgba_at(back, 1, 0), (std::vector<uint8_t>{0, 255, 0, 255}));
  EXPECT_EQ(rgba_at(back, 0, 1), (std::vector<uint8_t>{0, 0, 255, 128}));
  EXPECT_EQ(rgba_at(back, 1, 1), (std::vector<uint8_t>{255, 255, 255, 0}));
}

TEST(ImagePng, HandMadeRgbPngDecodesToItsColourWithOpaqueAlpha) {
  TempFolder dir;
  const std::string path = dir.file("one.png");
  write_bytes(path, as_string(kOnePixelPng));
  const og::Image im = og::read_png(path);
  ASSERT_EQ(im.width, 1);
  ASSERT_EQ(im.height, 1);
  EXPECT_EQ(im.rgba, (std::vector<uint8_t>{0x12, 0x34, 0x56, 0xff}));
}

TEST(ImagePng, SixteenBitGreyIsConvertedToRgba8) {
  TempFolder dir;
  const std::string path = dir.file("grey16.png");
  write_bytes(path, as_string(kSixteenBitGreyPng));
  const og::Image im = og::read_png(path);
  ASSERT_EQ(im.width, 2);
  ASSERT_EQ(im.height, 1);
  EXPECT_EQ(im.rgba, (std::vector<uint8_t>{0x80, 0x80, 0x80, 0xff, 0xff, 0xff, 0xff, 0xff}));
}

TEST(ImagePng, MissingTruncatedGarbageAndEmptyFilesThrowIoErrorNamingThePath) {
  TempFolder dir;
  std::string msg;

  const std::string missing = dir.file("missing.png");
  EXPECT_IO_ERROR_NAMING(og::read_png(missing), missing, msg);
  EXPECT_TRUE(contains(msg, "No such file or directory")) << msg;

  const std::string valid = dir.file("valid.png");
  og::write_png(busy_image(40, 30), valid);  // incompressible: IDAT is most of the file
  const std::string bytes = read_bytes(valid);
  for (const size_t keep : {size_t(4), size_t(8), size_t(20), size_t(40), bytes.size() / 2, bytes.size() - 12,
                            bytes.size() - 1}) {
    const std::string truncated = dir.file("truncated_" + std::to_string(keep) + ".png");
    write_bytes(truncated, bytes.substr(0, keep));
    EXPECT_IO_ERROR_NAMING(og::read_png(truncated), truncated, msg);
    EXPECT_TRUE(contains(msg, keep < 8 ? "not a PNG" : "truncated PNG")) << msg;
  }
  // One flipped bit in the pixel data is caught by the chunk CRC.
  std::string flipped = bytes;
  flipped[bytes.size() / 2] = char(flipped[bytes.size() / 2] ^ 0x10);
  const std::string corrupt = dir.file("corrupt.png");
  write_bytes(corrupt, flipped);
  EXPECT_IO_ERROR_NAMING(og::read_png(corrupt), corrupt, msg);
  EXPECT_TRUE(contains(msg, "CRC mismatch in the IDAT chunk")) << msg;
  // Bytes after IEND are ignored, as other decoders do.
  const std::string trailing = dir.file("trailing.png");
  write_bytes(trailing, bytes + "extra");
  EXPECT_EQ(og::read_png(trailing).rgba, og::read_png(valid).rgba);

  const std::string garbage = dir.file("garbage.png");
  write_bytes(garbage, "this is not a picture at all, just some text pretending to be one");
  EXPECT_IO_ERROR_NAMING(og::read_png(garbage), garbage, msg);
  EXPECT_TRUE(contains(msg, "not a PNG")) << msg;

  const std::string jpeg = dir.file("photo.png");  // a JPEG's first bytes: not read (PNG only)
  write_bytes(jpeg, std::string("\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00", 20));
  EXPECT_IO_ERROR_NAMING(og::read_png(jpeg), jpeg, msg);

  const std::string bad_chunks = dir.file("bad_chunks.png");
  write_bytes(bad_chunks, std::string("\x89PNG\r\n\x1a\n", 8) + std::string(64, '\x7f'));
  EXPECT_IO_ERROR_NAMING(og::read_png(bad_chunks), bad_chunks, msg);
  EXPECT_TRUE(contains(msg, "corrupt PNG")) << msg;

  // Well-formed chunks whose contents stb refuses (bit depth 3): stb's reason is reported.
  std::string bad_depth = as_string(kOnePixelPng);
  bad_depth[24] = 3;
  const uint32_t crc = uint32_t(crc32(0L, reinterpret_cast<const Bytef*>(bad_depth.data() + 12), 17));
  for (int i = 0; i < 4; ++i) bad_depth[size_t(29 + i)] = char(uint8_t(crc >> (24 - 8 * i)));
  const std::string depth3 = dir.file("depth3.png");
  write_bytes(depth3, bad_depth);
  EXPECT_IO_ERROR_NAMING(og::read_png(depth3), depth3, msg);
  EXPECT_TRUE(contains(msg, "cannot decode PNG (")) << msg;

  const std::string empty = dir.file("empty.png");
  write_bytes(empty, "");
  EXPECT_IO_ERROR_NAMING(og::read_png(empty), empty, msg);

  EXPECT_IO_ERROR_NAMING(og::read_png(dir.path().string()), dir.path().string(), msg);
  EXPECT_TRUE(contains(msg, "folder")) << msg;
}

TEST(ImagePng, WritingIntoAMissingFolderThrowsAndLeavesNothingBehind) {
  TempFolder dir;
  const std::string path = (dir.path() / "no_such_folder" / "shot.png").string();
  std::string msg;
  EXPECT_IO_ERROR_NAMING(og::write_png(busy_image(4, 4), path), path, msg);
  EXPECT_TRUE(contains(msg, "No such file or directory")) << msg;
  EXPECT_FALSE(fs::exists(dir.path() / "no_such_folder"));
  EXPECT_TRUE(dir.entries().empty());
}

TEST(ImagePng, InconsistentOrEmptyImagesAreRejectedBeforeWriting) {
  TempFolder dir;
  og::Image short_data = make_image(3, 3);
  short_data.rgba.pop_back();
  EXPECT_THROW(og::write_png(short_data, dir.file("a.png")), og::ArgumentError);
  EXPECT_THROW(og::write_png(og::Image{}, dir.file("b.png")), og::ArgumentError);
  og::Image negative;
  negative.width = -2;
  negative.height = -2;
  EXPECT_THROW(og::write_png(negative, dir.file("c.png")), og::ArgumentError);
  EXPECT_TRUE(dir.entries().empty());
}

// --------------------------------------------------------------------------------------------
// Flipping

TEST(ImageFlip, RowsAreReversedForOddAndEvenHeightsAndTwiceIsIdentity) {
  for (const int h : {1, 2, 3, 6}) {
    const og::Image original = busy_image(5, h);
    og::Image im = original;
    og::flip_vertically(im);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < 5; ++x) EXPECT_EQ(rgba_at(im, x, y), rgba_at(original, x, h - 1 - y)) << x << "," << y;
    og::flip_vertically(im);
    EXPECT_EQ(im.rgba, original.rgba);
  }
  og::Image empty;
  og::flip_vertically(empty);
  EXPECT_TRUE(empty.empty());
  og::Image bad = make_image(2, 2);
  bad.rgba.resize(3);
  EXPECT_THROW(og::flip_vertically(bad), og::ArgumentError);
}

// --------------------------------------------------------------------------------------------
// Comparison

TEST(ImageCompare, IdenticalImagesGiveZerosAndAGreyDiffAtAThirdOfTheReference) {
  const og::Image im = busy_image(9, 7);
  const og::ImageDiff d = og::compare_images(im, im, 0);
  EXPECT_TRUE(d.same_size);
  EXPECT_EQ(d.max_channel_diff, 0.0);
  EXPECT_EQ(d.mean_abs_diff, 0.0);
  EXPECT_EQ(d.fraction_pixels_over, 0.0);
  ASSERT_EQ(d.diff.width, 9);
  ASSERT_EQ(d.diff.height, 7);
  ASSERT_EQ(d.diff.rgba.size(), im.rgba.size());
  for (int y = 0; y < 7; ++y)
    for (int x = 0; x < 9; ++x) {
      const uint8_t* p = pixel(im, x, y);
      const auto grey = uint8_t((p[0] + p[1] + p[2]) / 9);
      EXPECT_EQ(rgba_at(d.diff, x, y), (std::vector<uint8_t>{grey, grey, grey, 255})) << x << "," << y;
    }
}

TEST(ImageCompare, OneChangedPixelGivesItsDifferenceItsFractionAndARedPixelThere) {
  const og::Image ref = make_image(8, 5, 100);
  og::Image act = ref;
  set_pixel(act, 6, 3, 100, 30, 100, 100);  // green off by 70
  const og::ImageDiff d = og::compare_images(ref, act, 0);
  EXPECT_TRUE(d.same_size);
  EXPECT_EQ(d.max_channel_diff, 70.0);
  EXPECT_DOUBLE_EQ(d.mean_abs_diff, 70.0 / (8 * 5 * 4));
  EXPECT_DOUBLE_EQ(d.fraction_pixels_over, 1.0 / (8 * 5));
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 8; ++x) {
      const std::vector<uint8_t> p = rgba_at(d.diff, x, y);
      if (x == 6 && y == 3) {
        EXPECT_GT(p[0], 100 / 3) << "the red must stand out from the grey";
        EXPECT_EQ(p[1], 0);
        EXPECT_EQ(p[2], 0);
      } else {
        EXPECT_EQ(p, (std::vector<uint8_t>{33, 33, 33, 255})) << x << "," << y;
      }
      EXPECT_EQ(p[3], 255);
    }

  // The red grows with the difference, and is full for the largest one.
  og::Image worse = ref;
  set_pixel(worse, 6, 3, 100, 255, 100, 100);
  og::Image worst = make_image(8, 5, 0);
  set_pixel(worst, 6, 3, 255, 0, 0, 0);
  const og::ImageDiff d2 = og::compare_images(ref, worse, 0);
  const og::ImageDiff d3 = og::compare_images(make_image(8, 5, 0), worst, 0);
  EXPECT_EQ(d2.max_channel_diff, 155.0);
  EXPECT_GT(rgba_at(d2.diff, 6, 3)[0], rgba_at(d.diff, 6, 3)[0]);
  EXPECT_EQ(d3.max_channel_diff, 255.0);
  EXPECT_EQ(rgba_at(d3.diff, 6, 3), (std::vector<uint8_t>{255, 0, 0, 255}));

  // A difference in alpha alone counts too.
  og::Image alpha = ref;
  pixel(alpha, 0, 0)[3] = 101;
  EXPECT_DOUBLE_EQ(og::compare_images(ref, alpha, 0).fraction_pixels_over, 1.0 / 40);
}

TEST(ImageCompare, ToleranceIsTheLargestDifferenceThatStillCountsAsEqual) {
  const og::Image ref = make_image(4, 4, 50);
  og::Image act = ref;
  set_pixel(act, 1, 1, 55, 50, 50, 50);   // off by 5
  set_pixel(act, 2, 3, 50, 50, 40, 50);   // off by 10
  auto over = [&](int tol) { return og::compare_images(ref, act, tol).fraction_pixels_over * 16; };
  EXPECT_DOUBLE_EQ(over(0), 2.0);
  EXPECT_DOUBLE_EQ(over(4), 2.0);
  EXPECT_DOUBLE_EQ(over(5), 1.0);
  EXPECT_DOUBLE_EQ(over(9), 1.0);
  EXPECT_DOUBLE_EQ(over(10), 0.0);
  EXPECT_DOUBLE_EQ(over(255), 0.0);
  const og::ImageDiff d = og::compare_images(ref, act, 5);
  EXPECT_EQ(d.max_channel_diff, 10.0);  // reported whatever the tolerance
  EXPECT_DOUBLE_EQ(d.mean_abs_diff, 15.0 / 64);
  EXPECT_EQ(rgba_at(d.diff, 1, 1), (std::vector<uint8_t>{16, 16, 16, 255}));  // within tolerance: grey
  EXPECT_EQ(rgba_at(d.diff, 2, 3)[1], 0);                                        // over: red
  EXPECT_GT(rgba_at(d.diff, 2, 3)[0], 16);
  EXPECT_THROW(og::compare_images(ref, act, -1), og::ArgumentError);
  EXPECT_THROW(og::compare_images(ref, act, 256), og::ArgumentError);
}

TEST(ImageCompare, DifferentSizesAreFlaggedWithAnEmptyDiff) {
  for (const auto& [w, h] : {std::pair{4, 3}, std::pair{3, 4}, std::pair{0, 0}}) {
    const og::ImageDiff d = og::compare_images(make_image(3, 3), make_image(w, h), 0);
    EXPECT_FALSE(d.same_size) << w << "x" << h;
    EXPECT_TRUE(d.diff.empty());
    EXPECT_TRUE(d.diff.rgba.empty());
    EXPECT_EQ(d.fraction_pixels_over, 0.0);
  }
  const og::ImageDiff both_empty = og::compare_images(og::Image{}, og::Image{}, 0);
  EXPECT_TRUE(both_empty.same_size);
  EXPECT_EQ(both_empty.fraction_pixels_over, 0.0);
  EXPECT_TRUE(both_empty.diff.empty());
}

// --------------------------------------------------------------------------------------------
// Atomic file writes

TEST(AtomicFile, NewFileGetsTheBytesAndMode0644AndNoTemporaryFileRemains) {
  TempFolder dir;
  const std::string path = dir.file("new.bin");
  const std::string bytes("a\0b\nc", 5);
  og::write_file_atomic(path, bytes);
  EXPECT_EQ(read_bytes(path), bytes);
  EXPECT_EQ(fs::status(path).permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read | fs::perms::others_read);
  og::write_file_atomic(dir.file("empty.bin"), nullptr, 0);
  EXPECT_EQ(fs::file_size(dir.file("empty.bin")), 0u);
  EXPECT_EQ(dir.entries(), (std::vector<std::string>{"empty.bin", "new.bin"}));
}

TEST(AtomicFile, OverwritingReplacesTheWholeFileAndKeepsItsMode) {
  TempFolder dir;
  const std::string path = dir.file("data.txt");
  og::write_file_atomic(path, std::string(100000, 'x'));
  fs::permissions(path, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  og::write_file_atomic(path, "short");
  EXPECT_EQ(read_bytes(path), "short");
  EXPECT_EQ(fs::status(path).permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"data.txt"});
}

TEST(AtomicFile, ReplacesTheFileRatherThanWritingIntoIt) {
  // A hard link to the old file still sees the old contents: the name now points at a new file.
  TempFolder dir;
  const std::string path = dir.file("doc.txt");
  og::write_file_atomic(path, "old contents");
  fs::create_hard_link(path, dir.file("old_link.txt"));
  og::write_file_atomic(path, "new");
  EXPECT_EQ(read_bytes(path), "new");
  EXPECT_EQ(read_bytes(dir.file("old_link.txt")), "old contents");
}

TEST(AtomicFile, FailureHalfWayThroughLeavesThePreviousContentsAndNoTemporaryFile) {
  // A file size limit makes write() fail part-way (EFBIG), as a full disk would; root is bound by it too.
  TempFolder dir;
  const std::string path = dir.file("keep.bin");
  const std::string previous = "the previous contents, which must survive";
  og::write_file_atomic(path, previous);

  struct rlimit old_limit {};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old_limit), 0);
  struct sigaction ignore {}, old_action {};
  ignore.sa_handler = SIG_IGN;
  ASSERT_EQ(::sigaction(SIGXFSZ, &ignore, &old_action), 0);
  struct rlimit small = old_limit;
  small.rlim_cur = 4096;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  std::string msg;
  EXPECT_IO_ERROR_NAMING(og::write_file_atomic(path, std::string(100000, 'y')), path, msg);
  ::setrlimit(RLIMIT_FSIZE, &old_limit);
  ::sigaction(SIGXFSZ, &old_action, nullptr);
  EXPECT_TRUE(contains(msg, "while writing")) << msg;

  EXPECT_EQ(read_bytes(path), previous);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"keep.bin"});
}

/// Tries to overwrite `path` in a read-only folder; returns "" when write_file_atomic threw an
/// IoError naming the path and the permission problem, else what went wrong.
std::string overwrite_in_read_only_folder(const std::string& path) {
  try {
    og::write_file_atomic(path, "replacement");
    return "no exception";
  } catch (const og::IoError& e) {
    const std::string msg = e.what();
    if (msg.rfind(path + ": ", 0) != 0) return "message does not start with the path: " + msg;
    if (!contains(msg, "cannot create a file in folder") || !contains(msg, "Permission denied"))
      return "message does not name the problem: " + msg;
    return "";
  } catch (const std::exception& e) {
    return std::string("wrong exception: ") + e.what();
  }
}

TEST(AtomicFile, ReadOnlyFolderThrowsNamingTheProblemAndLeavesThePreviousContents) {
  TempFolder dir;
  const fs::path ro = dir.path() / "read_only";
  fs::create_directory(ro);
  const std::string path = (ro / "keep.txt").string();
  og::write_file_atomic(path, "previous");
  fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                          fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);

  if (::geteuid() != 0) {
    EXPECT_EQ(overwrite_in_read_only_folder(path), "");
  } else {
    // Root ignores folder permissions: try it in a child that has become nobody (65534).
    const std::string result = og::test::run_as_nobody([&] { return overwrite_in_read_only_folder(path); });
    ASSERT_NE(result, "child failed");
    if (result.rfind("SKIP: ", 0) == 0) GTEST_SKIP() << "running as root and " << result.substr(6);
    EXPECT_EQ(result, "");
  }
  EXPECT_EQ(read_bytes(path), "previous");
  EXPECT_EQ(dir.entries(ro), std::vector<std::string>{"keep.txt"});
}

TEST(AtomicFile, MissingFolderAndAFolderInTheWayAreReportedAndLeaveNothing) {
  TempFolder dir;
  std::string msg;
  const std::string missing = (dir.path() / "nope" / "f.txt").string();
  EXPECT_IO_ERROR_NAMING(og::write_file_atomic(missing, "x"), missing, msg);
  EXPECT_TRUE(contains(msg, "cannot create a file in folder '" + (dir.path() / "nope").string() + "'")) << msg;
  EXPECT_TRUE(contains(msg, "(No such file or directory)")) << msg;

  fs::create_directory(dir.path() / "sub");
  fs::create_directory(dir.path() / "sub" / "in_the_way");
  const std::string folder_target = (dir.path() / "sub" / "in_the_way").string();
  EXPECT_IO_ERROR_NAMING(og::write_file_atomic(folder_target, "x"), folder_target, msg);
  EXPECT_TRUE(contains(msg, "is a folder")) << msg;
  EXPECT_EQ(dir.entries(dir.path() / "sub"), std::vector<std::string>{"in_the_way"});

  // Special files are never replaced (a device node would otherwise become a plain file).
  const std::string fifo = (dir.path() / "sub" / "pipe").string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_IO_ERROR_NAMING(og::write_file_atomic(fifo, "x"), fifo, msg);
  EXPECT_TRUE(contains(msg, "not a regular file")) << msg;
  EXPECT_TRUE(fs::is_fifo(fifo));
  EXPECT_EQ(dir.entries(dir.path() / "sub"), (std::vector<std::string>{"in_the_way", "pipe"}));

  const std::string trailing_slash = dir.path().string() + "/";
  EXPECT_IO_ERROR_NAMING(og::write_file_atomic(trailing_slash, "x"), trailing_slash, msg);
  EXPECT_IO_ERROR_NAMING(og::write_file_atomic("", "x"), "", msg);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"sub"});
}

}  // namespace
