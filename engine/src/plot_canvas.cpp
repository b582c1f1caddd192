#include "engine/plot_canvas.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <vector>

#include "engine/error.h"

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wsign-conversion"
#pragma GCC diagnostic ignored "-Wdouble-promotion"
#pragma GCC diagnostic ignored "-Wcast-qual"
#pragma GCC diagnostic ignored "-Wunused-function"
#define STB_TRUETYPE_IMPLEMENTATION
#define STBTT_STATIC
#include <stb/stb_truetype.h>
#pragma GCC diagnostic pop

namespace og::plot {

Canvas::Canvas(int width_px, int height_px, Rgba background) {
  if (width_px <= 0 || height_px <= 0) throw ArgumentError("plot canvas: width and height must be positive");
  image_.width = width_px;
  image_.height = height_px;
  image_.rgba.resize(static_cast<size_t>(width_px) * static_cast<size_t>(height_px) * 4);
  fill_rect(0, 0, width_px, height_px, background);
}

void Canvas::blend(int x, int y, Rgba c, double alpha) {
  if (x < 0 || y < 0 || x >= image_.width || y >= image_.height) return;
  const double a = std::clamp(alpha * c.a / 255.0, 0.0, 1.0);
  std::uint8_t* p = &image_.rgba[(static_cast<size_t>(y) * static_cast<size_t>(image_.width) + static_cast<size_t>(x)) * 4];
  const std::uint8_t src[3] = {c.r, c.g, c.b};
  for (int k = 0; k < 3; ++k) p[k] = static_cast<std::uint8_t>(std::lround(p[k] * (1.0 - a) + src[k] * a));
  p[3] = 255;
}

void Canvas::fill_rect(int x0, int y0, int x1, int y1, Rgba c) {
  x0 = std::max(x0, 0);
  y0 = std::max(y0, 0);
  x1 = std::min(x1, image_.width);
  y1 = std::min(y1, image_.height);
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) blend(x, y, c);
}

void Canvas::hline_centred(double x0, double x1, double y, Rgba c, int thickness) {
  const int yi = static_cast<int>(std::lround(y));
  fill_rect(static_cast<int>(x0), yi - thickness / 2, static_cast<int>(x1), yi - thickness / 2 + thickness, c);
}

void Canvas::dashed_hline_centred(double x0, double x1, double y, Rgba c, int thickness) {
  for (double x = x0; x < x1; x += 10) hline_centred(x, std::min(x + 6, x1), y, c, thickness);
}

void Canvas::disc(double cx, double cy, double r, Rgba c) {
  for (int y = static_cast<int>(std::floor(cy - r - 1)); y <= static_cast<int>(std::ceil(cy + r + 1)); ++y)
    for (int x = static_cast<int>(std::floor(cx - r - 1)); x <= static_cast<int>(std::ceil(cx + r + 1)); ++x)
      blend(x, y, c, std::clamp(r + 0.5 - std::hypot(x + 0.5 - cx, y + 0.5 - cy), 0.0, 1.0));
}

void Canvas::diamond(double cx, double cy, double r, Rgba c) {
  for (int y = static_cast<int>(std::floor(cy - r - 1)); y <= static_cast<int>(std::ceil(cy + r + 1)); ++y)
    for (int x = static_cast<int>(std::floor(cx - r - 1)); x <= static_cast<int>(std::ceil(cx + r + 1)); ++x)
      blend(x, y, c, std::clamp(r + 0.5 - (std::fabs(x + 0.5 - cx) + std::fabs(y + 0.5 - cy)), 0.0, 1.0));
}

namespace {

std::vector<std::uint32_t> decode_utf8(const std::string& s) {
  std::vector<std::uint32_t> out;
  for (size_t i = 0; i < s.size();) {
    const auto b = static_cast<unsigned char>(s[i]);
    if (b < 0x80) {
      out.push_back(b);
      i += 1;
    } else if ((b & 0xE0) == 0xC0 && i + 1 < s.size()) {
      out.push_back(((b & 0x1Fu) << 6) | (static_cast<unsigned char>(s[i + 1]) & 0x3Fu));
      i += 2;
    } else {
      out.push_back('?');
      i += 1;
    }
  }
  return out;
}

}  // namespace

struct Font::Impl {
  std::vector<unsigned char> data;
  stbtt_fontinfo info{};
};

Font::Font(const std::string& path) : impl_(std::make_unique<Impl>()) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "the plot font is missing (install fonts-dejavu-core)");
  std::vector<unsigned char>& d = impl_->data;
  d.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  const auto u16 = [&](size_t o) { return static_cast<unsigned>(d[o] << 8 | d[o + 1]); };
  const auto u32 = [&](size_t o) { return static_cast<std::uint32_t>(u16(o)) << 16 | u16(o + 2); };
  const bool header_ok = d.size() >= 12 &&
                         (u32(0) == 0x00010000u || u32(0) == 0x74727565u /* true */ || u32(0) == 0x4F54544Fu /* OTTO */) &&
                         12 + 16 * static_cast<size_t>(u16(4)) <= d.size();
  if (!header_ok || !stbtt_InitFont(&impl_->info, d.data(), 0)) throw IoError(path, "not a TrueType font");
}

Font::~Font() = default;

double Font::width(const std::string& text, double px) const {
  const float scale = stbtt_ScaleForPixelHeight(&impl_->info, static_cast<float>(px));
  double w = 0;
  for (std::uint32_t cp : decode_utf8(text)) {
    int advance = 0, lsb = 0;
    stbtt_GetCodepointHMetrics(&impl_->info, static_cast<int>(cp), &advance, &lsb);
    w += static_cast<double>(advance) * scale;
  }
  return w;
}

void Font::draw(Canvas& canvas, const std::string& text, double x, double y_baseline, double px, Rgba c, double align) const {
  const float scale = stbtt_ScaleForPixelHeight(&impl_->info, static_cast<float>(px));
  double pen = x - align * width(text, px);
  for (std::uint32_t cp_u : decode_utf8(text)) {
    const int cp = static_cast<int>(cp_u);
    int advance = 0, lsb = 0;
    stbtt_GetCodepointHMetrics(&impl_->info, cp, &advance, &lsb);
    int w = 0, h = 0, xoff = 0, yoff = 0;
    unsigned char* bitmap = stbtt_GetCodepointBitmap(&impl_->info, scale, scale, cp, &w, &h, &xoff, &yoff);
    const int ox = static_cast<int>(std::lround(pen)) + xoff;
    const int oy = static_cast<int>(std::lround(y_baseline)) + yoff;
    for (int j = 0; j < h; ++j)
      for (int i = 0; i < w; ++i) canvas.blend(ox + i, oy + j, c, bitmap[j * w + i] / 255.0);
    stbtt_FreeBitmap(bitmap, nullptr);
    pen += static_cast<double>(advance) * scale;
  }
}

double nice_step(double range, int target) {
  const double raw = range / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * p >= raw) return m * p;
  return 10.0 * p;
}

std::string tick_label(double v, double step) {
  const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, std::fabs(v) < step * 1e-6 ? 0.0 : v);
  return buf;
}

}  // namespace og::plot
