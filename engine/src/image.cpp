// RGBA8 images: PNG decoding through stb_image, encoding through stb_image_write (with zlib doing
// the deflate), files written through write_file_atomic, and image comparison for snapshot tests.
//
// stb is compiled here and only here, with static linkage so its symbols cannot clash with another
// copy elsewhere; tinygltf in mesh_io.cpp is built without its stb parts.
#include "engine/image.h"

#include <zlib.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>
#include <string>
#include <system_error>

#include "engine/file_io.h"
#include "engine/error.h"

namespace {

/// stb_image_write's deflate replaced by zlib's (faster, smaller files). Returns a malloc'd buffer
/// (stb frees it with free()) or null.
unsigned char* og_zlib_compress(unsigned char* data, int data_len, int* out_len, int quality) {
  if (data_len < 0) return nullptr;
  uLongf size = compressBound(uLong(data_len));
  auto* out = static_cast<unsigned char*>(std::malloc(size));
  if (!out) return nullptr;
  const int level = std::clamp(quality, 1, 9);
  if (compress2(out, &size, data, uLong(data_len), level) != Z_OK || size > uLongf(INT_MAX)) {
    std::free(out);
    return nullptr;
  }
  *out_len = int(size);
  return out;
}

}  // namespace

// Third-party code: keep its warnings out of ours.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wsign-conversion"
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wdouble-promotion"
#pragma GCC diagnostic ignored "-Wcast-qual"
#pragma GCC diagnostic ignored "-Wold-style-cast"
#pragma GCC diagnostic ignored "-Wuseless-cast"
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#define STBI_NO_STDIO  // files are read here, so errors can name the system's reason
#include <stb_image.h>
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STBI_WRITE_NO_STDIO
#define STBIW_ZLIB_COMPRESS og_zlib_compress
#include <stb_image_write.h>
#pragma GCC diagnostic pop

namespace og {
namespace {

constexpr uint8_t kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

uint32_t load_be32(const std::string& b, size_t at) {
  return uint32_t(uint8_t(b[at])) << 24 | uint32_t(uint8_t(b[at + 1])) << 16 | uint32_t(uint8_t(b[at + 2])) << 8 |
         uint32_t(uint8_t(b[at + 3]));
}

/// Checks the chunk layout of a PNG (signature already checked) before stb decodes it: every chunk
/// fits the file and has a good CRC, the first one is IHDR, and IEND is there. stb does not check
/// CRCs, and its reasons for a cut-off file are cryptic, so this is where truncation is named.
void check_png_chunks(const std::string& path, const std::string& bytes) {
  size_t at = sizeof kPngSignature;
  bool first = true;
  while (true) {
    const size_t left = bytes.size() - at;
    if (left == 0) throw IoError(path, "truncated PNG: the file ends at byte " + std::to_string(at) + " without an IEND chunk");
    if (left < 8)
      throw IoError(path, "truncated PNG: chunk header at byte " + std::to_string(at) + " is cut off");
    const uint32_t len = load_be32(bytes, at);
    const std::string type = bytes.substr(at + 4, 4);
    if (!std::all_of(type.begin(), type.end(), [](char c) {
          return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z');
        }))
      throw IoError(path, "corrupt PNG: bad chunk type at byte " + std::to_string(at));
    if (len > 0x7fffffffu)
      throw IoError(path, "corrupt PNG: " + type + " chunk at byte " + std::to_string(at) + " has a bad length");
    if (first && type != "IHDR") throw IoError(path, "corrupt PNG: the first chunk is " + type + ", not IHDR");
    first = false;
    if (left < 12 + size_t(len))
      throw IoError(path, "truncated PNG: " + type + " chunk at byte " + std::to_string(at) + " needs " +
                              std::to_string(12 + size_t(len)) + " bytes, only " + std::to_string(left) + " left");
    const auto crc = uint32_t(crc32(0L, reinterpret_cast<const Bytef*>(bytes.data() + at + 4), uInt(len + 4)));
    if (crc != load_be32(bytes, at + 8 + len))
      throw IoError(path, "corrupt PNG: CRC mismatch in the " + type + " chunk at byte " + std::to_string(at));
    if (type == "IEND") return;  // anything after IEND is ignored, as decoders do
    at += 12 + size_t(len);
  }
}

/// Bytes of an image's pixels, checked against its width and height.
size_t checked_byte_count(const Image& image, const char* what) {
  if (image.width < 0 || image.height < 0)
    throw ArgumentError(std::string(what) + ": negative image size " + std::to_string(image.width) + "x" +
                        std::to_string(image.height));
  const size_t n = size_t(image.width) * size_t(image.height) * 4;
  if (image.rgba.size() != n)
    throw ArgumentError(std::string(what) + ": a " + std::to_string(image.width) + "x" +
                        std::to_string(image.height) + " image needs " + std::to_string(n) +
                        " bytes of RGBA, it has " + std::to_string(image.rgba.size()));
  return n;
}

}  // namespace

Image read_png(const std::string& path) {
  const std::string bytes = read_whole_file(path);
  if (bytes.empty()) throw IoError(path, "empty file, not a PNG");
  if (bytes.size() < sizeof kPngSignature || std::memcmp(bytes.data(), kPngSignature, sizeof kPngSignature) != 0)
    throw IoError(path, "not a PNG file (no PNG signature)");
  if (bytes.size() > size_t(std::numeric_limits<int>::max())) throw IoError(path, "file too large for a PNG");
  check_png_chunks(path, bytes);
  int w = 0, h = 0, channels = 0;
  std::unique_ptr<stbi_uc, void (*)(void*)> pixels(
      stbi_load_from_memory(reinterpret_cast<const stbi_uc*>(bytes.data()), int(bytes.size()), &w, &h,
                            &channels, 4),
      stbi_image_free);
  if (!pixels) {
    const char* why = stbi_failure_reason();
    throw IoError(path, std::string("cannot decode PNG (") + (why ? why : "unknown reason") + ")");
  }
  if (w <= 0 || h <= 0) throw IoError(path, "PNG has no pixels");
  Image image;
  image.width = w;
  image.height = h;
  const size_t n = size_t(w) * size_t(h) * 4;
  image.rgba.assign(pixels.get(), pixels.get() + n);
  return image;
}

void write_png(const Image& image, const std::string& path) {
  checked_byte_count(image, path.c_str());
  if (image.empty()) throw ArgumentError(path + ": cannot write an empty image as PNG");
  if (image.width > std::numeric_limits<int>::max() / 4)
    throw ArgumentError(path + ": image too wide for PNG");

  struct Sink {
    std::string bytes;
    bool failed = false;
  } sink;
  auto append = [](void* context, void* data, int size) {
    auto* s = static_cast<Sink*>(context);
    if (s->failed || size <= 0) return;
    try {
      s->bytes.append(static_cast<const char*>(data), size_t(size));
    } catch (...) {  // never let an exception unwind through stb's C code (it would leak)
      s->failed = true;
    }
  };
  const int ok = stbi_write_png_to_func(append, &sink, image.width, image.height, 4, image.rgba.data(),
                                        image.width * 4);
  if (!ok || sink.failed) throw IoError(path, "PNG encoding failed (out of memory?)");
  write_file_atomic(path, sink.bytes);
}

void flip_vertically(Image& image) {
  checked_byte_count(image, "flip_vertically");
  const size_t row = size_t(image.width) * 4;
  uint8_t* top = image.rgba.data();
  uint8_t* bottom = top + row * size_t(image.height);
  for (int y = 0; y < image.height / 2; ++y) {
    bottom -= row;
    std::swap_ranges(top, top + row, bottom);
    top += row;
  }
}

// The diff image: every pixel shows the reference as grey (mean of its R, G and B) at a third of
// its brightness, so the picture stays recognisable; a pixel over the tolerance is pure red with
// red = 64 + 191 * (its largest channel difference / 255), so even a small difference shows.
// It is opaque everywhere.
ImageDiff compare_images(const Image& reference, const Image& actual, int pixel_tolerance) {
  if (pixel_tolerance < 0 || pixel_tolerance > 255)
    throw ArgumentError("compare_images: pixel tolerance " + std::to_string(pixel_tolerance) +
                        " is outside 0..255");
  const size_t n = checked_byte_count(reference, "compare_images (reference)");
  checked_byte_count(actual, "compare_images (actual)");
  ImageDiff d;
  if (reference.width != actual.width || reference.height != actual.height) return d;
  d.same_size = true;
  if (n == 0) return d;

  d.diff.width = reference.width;
  d.diff.height = reference.height;
  d.diff.rgba.resize(n);
  const uint8_t* r = reference.rgba.data();
  const uint8_t* a = actual.rgba.data();
  uint8_t* out = d.diff.rgba.data();
  int max_diff = 0;
  uint64_t sum = 0, over = 0;
  for (size_t i = 0; i < n; i += 4) {
    int pixel_max = 0;
    for (size_t c = 0; c < 4; ++c) {
      const int diff = std::abs(int(r[i + c]) - int(a[i + c]));
      pixel_max = std::max(pixel_max, diff);
      sum += uint64_t(diff);
    }
    max_diff = std::max(max_diff, pixel_max);
    if (pixel_max > pixel_tolerance) {
      ++over;
      out[i] = uint8_t(64 + (191 * pixel_max + 127) / 255);
      out[i + 1] = 0;
      out[i + 2] = 0;
    } else {
      const auto grey = uint8_t((int(r[i]) + int(r[i + 1]) + int(r[i + 2])) / 9);
      out[i] = out[i + 1] = out[i + 2] = grey;
    }
    out[i + 3] = 255;
  }
  d.max_channel_diff = max_diff;
  d.mean_abs_diff = double(sum) / double(n);
  d.fraction_pixels_over = double(over) / double(n / 4);
  return d;
}

}  // namespace og
