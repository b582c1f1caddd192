// write_error_plot(): the phantom evaluation's error plot, drawn in software into an og::Image.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "engine/error.h"
#include "engine/image.h"
#include "nhp/evaluation.h"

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

namespace og::nhp {
namespace {

constexpr int kPanelHeight_px = kErrorPlotHeight_px / 3;
constexpr int kLeft_px = 110, kRight_px = 30, kTop_px = 44, kBottom_px = 26;  // plot area margins in a panel

struct Rgba {
  uint8_t r, g, b, a;
};

constexpr Rgba kBackground{255, 255, 255, 255};
constexpr Rgba kAxis{40, 40, 40, 255};
constexpr Rgba kGrid{225, 225, 225, 255};
constexpr Rgba kZero{0, 0, 0, 255};
constexpr std::array<Rgba, 4> kSeriesColours{{{31, 119, 180, 255}, {214, 39, 40, 255}, {44, 160, 44, 255}, {148, 103, 189, 255}}};

class Canvas {
 public:
  Canvas(int w, int h) {
    image_.width = w;
    image_.height = h;
    image_.rgba.resize(static_cast<size_t>(w) * static_cast<size_t>(h) * 4);
    fill_rect(0, 0, w, h, kBackground);
  }
  Image& image() { return image_; }

  /// Blends colour c with coverage `alpha` (0..1) times c.a into pixel (x, y).
  void blend(int x, int y, Rgba c, double alpha = 1.0) {
    if (x < 0 || y < 0 || x >= image_.width || y >= image_.height) return;
    const double a = std::clamp(alpha * c.a / 255.0, 0.0, 1.0);
    uint8_t* p = &image_.rgba[(static_cast<size_t>(y) * static_cast<size_t>(image_.width) + static_cast<size_t>(x)) * 4];
    const uint8_t src[3] = {c.r, c.g, c.b};
    for (int k = 0; k < 3; ++k) p[k] = static_cast<uint8_t>(std::lround(p[k] * (1.0 - a) + src[k] * a));
    p[3] = 255;
  }
  void fill_rect(int x0, int y0, int x1, int y1, Rgba c) {
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) blend(x, y, c);
  }
  void hline(int x0, int x1, int y, Rgba c, int thickness = 1) { fill_rect(x0, y, x1, y + thickness, c); }
  void vline(int x, int y0, int y1, Rgba c, int thickness = 1) { fill_rect(x, y0, x + thickness, y1, c); }
  /// Anti-aliased filled disc.
  void disc(double cx, double cy, double r, Rgba c) {
    for (int y = static_cast<int>(std::floor(cy - r - 1)); y <= static_cast<int>(std::ceil(cy + r + 1)); ++y)
      for (int x = static_cast<int>(std::floor(cx - r - 1)); x <= static_cast<int>(std::ceil(cx + r + 1)); ++x) {
        const double d = std::hypot(x + 0.5 - cx, y + 0.5 - cy);
        blend(x, y, c, std::clamp(r + 0.5 - d, 0.0, 1.0));
      }
  }

 private:
  Image image_;
};

std::vector<uint32_t> decode_utf8(const std::string& s) {
  std::vector<uint32_t> out;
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

class Font {
 public:
  explicit Font(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "the plot font is missing (install fonts-dejavu-core)");
    data_.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    // stb_truetype trusts its input: check the sfnt header (version tag, table count, table
    // directory inside the file) before handing it over.
    const auto u16 = [&](size_t o) { return static_cast<unsigned>(data_[o] << 8 | data_[o + 1]); };
    const auto u32 = [&](size_t o) { return static_cast<uint32_t>(u16(o)) << 16 | u16(o + 2); };
    const bool header_ok = data_.size() >= 12 && (u32(0) == 0x00010000u || u32(0) == 0x74727565u /* true */ ||
                                                  u32(0) == 0x4F54544Fu /* OTTO */) &&
                           12 + 16 * static_cast<size_t>(u16(4)) <= data_.size();
    if (!header_ok || !stbtt_InitFont(&info_, data_.data(), 0)) throw IoError(path, "not a TrueType font");
  }
  /// Text width in pixels at height `px`.
  double width(const std::string& text, double px) const {
    const float scale = stbtt_ScaleForPixelHeight(&info_, static_cast<float>(px));
    double w = 0;
    for (uint32_t cp : decode_utf8(text)) {
      int advance = 0, lsb = 0;
      stbtt_GetCodepointHMetrics(&info_, static_cast<int>(cp), &advance, &lsb);
      w += static_cast<double>(advance) * scale;
    }
    return w;
  }
  /// Draws `text` with its baseline at y, starting at x; align: 0 left, 0.5 centre, 1 right.
  void draw(Canvas& canvas, const std::string& text, double x, double y_baseline, double px, Rgba c,
            double align = 0) const {
    const float scale = stbtt_ScaleForPixelHeight(&info_, static_cast<float>(px));
    double pen = x - align * width(text, px);
    for (uint32_t cp_u : decode_utf8(text)) {
      const int cp = static_cast<int>(cp_u);
      int advance = 0, lsb = 0;
      stbtt_GetCodepointHMetrics(&info_, cp, &advance, &lsb);
      int w = 0, h = 0, xoff = 0, yoff = 0;
      unsigned char* bitmap = stbtt_GetCodepointBitmap(&info_, scale, scale, cp, &w, &h, &xoff, &yoff);
      const int ox = static_cast<int>(std::lround(pen)) + xoff;
      const int oy = static_cast<int>(std::lround(y_baseline)) + yoff;
      for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i) canvas.blend(ox + i, oy + j, c, bitmap[j * w + i] / 255.0);
      stbtt_FreeBitmap(bitmap, nullptr);
      pen += static_cast<double>(advance) * scale;
    }
  }

 private:
  std::vector<unsigned char> data_;
  stbtt_fontinfo info_{};
};

/// A "nice" tick step (1, 2 or 5 times a power of ten) giving about `target` intervals over `range`.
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

}  // namespace

std::array<int, 2> error_plot_panel_rows(int i) {
  if (i < 0 || i > 2) throw ArgumentError("error_plot_panel_rows: panel must be 0, 1 or 2");
  return {i * kPanelHeight_px, (i + 1) * kPanelHeight_px};
}

void write_error_plot(const std::vector<ErrorSeries>& series, const std::string& png_path,
                      const std::string& font_path) {
  size_t photos = 0;
  for (const auto& s : series) photos += s.errors.size();
  if (photos == 0) throw ArgumentError("write_error_plot: no photo to plot");
  const Font font(font_path);
  Canvas canvas(kErrorPlotWidth_px, kErrorPlotHeight_px);
  static const std::array<const char*, 3> titles{"Roll", "Pitch", "Yaw"};

  // x slots: photos of a series side by side, one empty slot between series, half a slot at each end.
  const double slots = static_cast<double>(photos) + static_cast<double>(series.size() - 1) + 1.0;
  const double x0 = kLeft_px, x1 = kErrorPlotWidth_px - kRight_px;
  const double slot_px = (x1 - x0) / slots;

  for (int panel = 0; panel < 3; ++panel) {
    const int top = error_plot_panel_rows(panel)[0];
    const double y0 = top + kTop_px, y1 = top + kPanelHeight_px - kBottom_px;  // plot area rows
    // Symmetric y range covering every value and every mean ± SD.
    double extent = 0;
    for (const auto& s : series) {
      const auto v = axis_values(s, panel);
      for (double e : v) extent = std::max(extent, std::fabs(e));
      if (v.size() >= 2) extent = std::max(extent, std::fabs(stats::mean(v)) + stats::standard_deviation(v));
    }
    if (!(extent > 0) || !std::isfinite(extent)) extent = 1;
    const double step = nice_step(2 * extent, 6);
    const double limit = std::ceil(extent * 1.05 / step) * step;
    const auto y_px = [&](double deg) { return y0 + (limit - deg) / (2 * limit) * (y1 - y0); };

    // Grid, tick labels, axis title.
    for (double t = -limit; t <= limit + step * 1e-6; t += step) {
      const int y = static_cast<int>(std::lround(y_px(t)));
      canvas.hline(static_cast<int>(x0), static_cast<int>(x1), y, kGrid);
      canvas.hline(static_cast<int>(x0) - 6, static_cast<int>(x0), y, kAxis);
      font.draw(canvas, tick_label(t, step), x0 - 10, y + 6, 17, kAxis, 1.0);
    }
    font.draw(canvas, std::string(titles[static_cast<size_t>(panel)]).append(" error (°)"), 12, top + 28, 22, kAxis);

    // Per series: ±SD band, mean line, dots.
    double slot = 0.5;
    for (size_t si = 0; si < series.size(); ++si) {
      const Rgba colour = kSeriesColours[si % kSeriesColours.size()];
      const auto v = axis_values(series[si], panel);
      const double xs = x0 + slot * slot_px, xe = x0 + (slot + static_cast<double>(v.size())) * slot_px;
      if (v.size() >= 2) {
        const double m = stats::mean(v), sd = stats::standard_deviation(v);
        const Rgba band{colour.r, colour.g, colour.b, 50};
        canvas.fill_rect(static_cast<int>(xs), static_cast<int>(std::lround(y_px(m + sd))), static_cast<int>(xe),
                         static_cast<int>(std::lround(y_px(m - sd))), band);
        canvas.hline(static_cast<int>(xs), static_cast<int>(xe), static_cast<int>(std::lround(y_px(m))) - 1, colour, 3);
      }
      for (size_t i = 0; i < v.size(); ++i)
        canvas.disc(xs + (static_cast<double>(i) + 0.5) * slot_px, y_px(v[i]), 5.5, colour);
      slot += static_cast<double>(v.size()) + 1.0;
    }
    // Zero line and axes on top.
    canvas.hline(static_cast<int>(x0), static_cast<int>(x1), static_cast<int>(std::lround(y_px(0))), kZero, 2);
    canvas.vline(static_cast<int>(x0) - 1, static_cast<int>(y0), static_cast<int>(y1) + 1, kAxis, 2);
    canvas.hline(static_cast<int>(x0), static_cast<int>(x1), static_cast<int>(y1), kAxis);
  }

  // Legend (top right of the first panel): series name, mean ± SD as band and line.
  double lx = x1;
  for (size_t si = series.size(); si-- > 0;) {
    const std::string label = series[si].name.empty() ? std::string("series ").append(std::to_string(si + 1)) : series[si].name;
    const double w = font.width(label, 17);
    lx -= w;
    font.draw(canvas, label, lx, 28, 17, kAxis);
    lx -= 22;
    canvas.disc(lx + 8, 22, 5.5, kSeriesColours[si % kSeriesColours.size()]);
    lx -= 24;
  }
  font.draw(canvas, "dots: photos; line: mean; band: ±SD", x1, kPanelHeight_px - 6, 15, {110, 110, 110, 255}, 1.0);
  write_png(canvas.image(), png_path);
}

}  // namespace og::nhp
