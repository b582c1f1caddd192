// The guide experiments' strip plots (declared in navigation/experiments.h).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "engine/image.h"
#include "engine/plot_canvas.h"
#include "navigation/experiments.h"

namespace og::nav {
namespace {

using plot::Canvas;
using plot::Font;
using plot::Rgba;

constexpr Rgba kInk{40, 40, 40, 255}, kGrid{225, 225, 225, 255}, kOrange{255, 127, 14, 255};

std::string two_decimals(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", v);
  return buf;
}

}  // namespace

/// A strip plot of groups of strips: dots (spread over the strip width), our mean as a solid black
/// bar, the thesis's mean as a dashed orange bar with a diamond; y = 3D error in mm from 0.
void write_strip_plot(const std::string& path, const std::string& title, const std::vector<std::string>& group_names,
                      const std::vector<std::vector<PlotStrip>>& groups,
                      const std::vector<std::pair<std::string, Rgba>>& legend) {
  const int W = 1500, H = 760, L = 90, R = 20, T = 80, B = 150;
  Canvas cv(W, H);
  const Font font;
  double top = 0;
  for (const auto& g : groups)
    for (const auto& s : g) {
      for (double v : s.values_mm) top = std::max(top, v);
      if (std::isfinite(s.thesis_mean_mm)) top = std::max(top, s.thesis_mean_mm);
    }
  const double step = top > 2.5 ? 0.5 : (top > 1.2 ? 0.25 : 0.1);
  const double ymax = std::max(step, std::ceil(top * 1.05 / step) * step);
  const auto ypx = [&](double v) { return T + (ymax - v) / ymax * (H - T - B); };
  for (double t = 0; t <= ymax + 1e-9; t += step) {
    cv.hline_centred(L, W - R, ypx(t), kGrid);
    font.draw(cv, two_decimals(t), L - 10, ypx(t) + 6, 16, kInk, 1.0);
  }
  font.draw(cv, title, W / 2.0, 34, 24, kInk, 0.5);
  // y-axis title, written horizontally above the axis.
  font.draw(cv, "3D error (mm)", 12, T - 14, 17, kInk);
  const double gw = static_cast<double>(W - L - R) / static_cast<double>(groups.size());
  for (size_t g = 0; g < groups.size(); ++g) {
    const double gx = L + gw * static_cast<double>(g);
    const double sw = gw * 0.8 / static_cast<double>(groups[g].size());
    for (size_t si = 0; si < groups[g].size(); ++si) {
      const PlotStrip& s = groups[g][si];
      const double x0 = gx + gw * 0.1 + sw * static_cast<double>(si), x1 = x0 + sw;
      const size_t n = s.values_mm.size();
      for (size_t i = 0; i < n; ++i) {
        // Spread dots over the strip by a fixed pattern (no overplotting of equal values).
        const double f = n > 1 ? static_cast<double>((i * 7) % n) / static_cast<double>(n - 1) : 0.5;
        cv.disc(x0 + sw * (0.2 + 0.6 * f), ypx(s.values_mm[i]), 3.2, Rgba{s.colour.r, s.colour.g, s.colour.b, 170});
      }
      if (n > 0) {
        double m = 0;
        for (double v : s.values_mm) m += v;
        cv.hline_centred(x0 + sw * 0.1, x1 - sw * 0.1, ypx(m / static_cast<double>(n)), kInk, 3);
      }
      if (std::isfinite(s.thesis_mean_mm)) {
        cv.dashed_hline_centred(x0 + sw * 0.05, x1 - sw * 0.05, ypx(s.thesis_mean_mm), kOrange, 3);
        cv.diamond(x1 - sw * 0.05, ypx(s.thesis_mean_mm), 6, kOrange);
      }
    }
    // Group label: split "X direction (+3mm)" into two lines.
    const std::string& name = group_names[g];
    const auto cut = name.find(" (");
    font.draw(cv, name.substr(0, cut), gx + gw / 2, H - B + 26, 16, kInk, 0.5);
    if (cut != std::string::npos) font.draw(cv, name.substr(cut + 1), gx + gw / 2, H - B + 46, 16, kInk, 0.5);
  }
  cv.fill_rect(L - 1, T, L + 1, H - B + 1, kInk);
  cv.hline_centred(L, W - R, H - B, kInk, 2);
  // Legend.
  double lx = L + 10;
  const double ly = H - 50;
  for (const auto& [label, colour] : legend) {
    cv.disc(lx + 6, ly - 6, 5, colour);
    font.draw(cv, label, lx + 18, ly, 16, kInk);
    lx += font.width(label, 16) + 48;
  }
  cv.hline_centred(lx, lx + 26, ly - 6, kInk, 3);
  font.draw(cv, "our mean", lx + 32, ly, 16, kInk);
  lx += font.width("our mean", 16) + 60;
  cv.dashed_hline_centred(lx, lx + 26, ly - 6, kOrange, 3);
  cv.diamond(lx + 26, ly - 6, 6, kOrange);
  font.draw(cv, "thesis mean (Tables 3-5)", lx + 40, ly, 16, kInk);
  write_png(cv.image(), path);
}

/// Grouped bars: one group per name, one bar per series with its value above it; y from 0 mm.
void write_bar_chart(const std::string& path, const std::string& title, const std::vector<std::string>& group_names,
                     const std::vector<std::vector<double>>& values_mm, const std::vector<std::pair<std::string, Rgba>>& series) {
  const int W = 1500, H = 720, L = 90, R = 20, T = 80, B = 150;
  Canvas cv(W, H);
  const Font font;
  double top = 0;
  for (const auto& g : values_mm)
    for (double v : g) top = std::max(top, v);
  const double step = plot::nice_step(std::max(top, 0.1), 6);
  const double ymax = std::max(step, std::ceil(top * 1.12 / step) * step);
  const auto ypx = [&](double v) { return T + (ymax - v) / ymax * (H - T - B); };
  for (double t = 0; t <= ymax + 1e-9; t += step) {
    cv.hline_centred(L, W - R, ypx(t), kGrid);
    font.draw(cv, plot::tick_label(t, step), L - 10, ypx(t) + 6, 16, kInk, 1.0);
  }
  font.draw(cv, title, W / 2.0, 34, 24, kInk, 0.5);
  font.draw(cv, "mean 3D error (mm)", 12, T - 14, 17, kInk);
  const double gw = static_cast<double>(W - L - R) / static_cast<double>(std::max<size_t>(1, group_names.size()));
  for (size_t g = 0; g < group_names.size(); ++g) {
    const double gx = L + gw * static_cast<double>(g);
    const size_t n = g < values_mm.size() ? values_mm[g].size() : 0;
    const double bw = gw * 0.8 / static_cast<double>(std::max<size_t>(1, series.size()));
    for (size_t k = 0; k < n && k < series.size(); ++k) {
      const double v = values_mm[g][k];
      if (!std::isfinite(v)) continue;
      const double x0 = gx + gw * 0.1 + bw * static_cast<double>(k);
      cv.fill_rect(static_cast<int>(x0 + 2), static_cast<int>(ypx(v)), static_cast<int>(x0 + bw - 2), static_cast<int>(ypx(0)),
                   series[k].second);
      font.draw(cv, two_decimals(v), x0 + bw / 2, ypx(v) - 6, 14, kInk, 0.5);
    }
    // Group label on up to two lines, split at the comma or the middle space.
    const std::string& name = group_names[g];
    std::string a = name, b;
    if (font.width(name, 16) > gw - 8) {
      auto cut = name.find(", ");
      if (cut == std::string::npos) cut = name.find(' ', name.size() / 2);
      if (cut == std::string::npos) cut = name.rfind(' ');
      if (cut != std::string::npos) {
        a = name.substr(0, cut);
        b = name.substr(name[cut] == ',' ? cut + 2 : cut + 1);
      }
    }
    font.draw(cv, a, gx + gw / 2, H - B + 26, 16, kInk, 0.5);
    if (!b.empty()) font.draw(cv, b, gx + gw / 2, H - B + 46, 16, kInk, 0.5);
  }
  cv.fill_rect(L - 1, T, L + 1, H - B + 1, kInk);
  cv.hline_centred(L, W - R, H - B, kInk, 2);
  double lx = L + 10;
  const double ly = H - 50;
  for (const auto& [label, colour] : series) {
    cv.fill_rect(static_cast<int>(lx), static_cast<int>(ly - 12), static_cast<int>(lx + 12), static_cast<int>(ly), colour);
    font.draw(cv, label, lx + 18, ly, 16, kInk);
    lx += font.width(label, 16) + 48;
  }
  write_png(cv.image(), path);
}

}  // namespace og::nav
