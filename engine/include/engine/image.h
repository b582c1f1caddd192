#pragma once
// RGBA8 images: PNG read/write and comparison with a tolerance (for snapshot tests).
#include <cstdint>
#include <string>
#include <vector>

namespace og {

struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgba;  ///< width * height * 4 bytes, rows top to bottom
  bool empty() const { return width == 0 || height == 0; }
};

/// Reads a PNG (any bit depth/colour type stb_image reads), converted to RGBA8. Throws og::IoError.
Image read_png(const std::string& path);
/// Writes an RGBA8 PNG atomically (temp file, fsync, rename). Throws og::IoError.
void write_png(const Image& image, const std::string& path);
/// Flips rows in place (OpenGL reads bottom-up).
void flip_vertically(Image& image);

struct ImageDiff {
  bool same_size = false;
  double max_channel_diff = 0;        ///< 0..255
  double mean_abs_diff = 0;           ///< over all channels, 0..255
  double fraction_pixels_over = 0;    ///< pixels with any channel differing by more than `pixel_tolerance`
  Image diff;                         ///< visualisation: grey reference, differing pixels red (intensity = difference)
};

/// Compares two images; a pixel counts as different when a channel differs by more than
/// `pixel_tolerance` (0..255).
ImageDiff compare_images(const Image& reference, const Image& actual, int pixel_tolerance);

}  // namespace og
