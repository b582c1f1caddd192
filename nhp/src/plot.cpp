// write_error_plot(): the phantom evaluation's error plot, drawn in software into an og::Image.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "engine/error.h"
#include "engine/image.h"
#include "engine/plot_canvas.h"
#include "nhp/evaluation.h"

namespace og::nhp {
namespace {

constexpr int kPanelHeight_px = kErrorPlotHeight_px / 3;
constexpr int kLeft_px = 110, kRight_px = 30, kTop_px = 44, kBottom_px = 26;  // plot area margins in a panel

using plot::Canvas;
using plot::Font;
using plot::nice_step;
using plot::Rgba;
using plot::tick_label;

constexpr Rgba kBackground{255, 255, 255, 255};
constexpr Rgba kAxis{40, 40, 40, 255};
constexpr Rgba kGrid{225, 225, 225, 255};
constexpr Rgba kZero{0, 0, 0, 255};
constexpr std::array<Rgba, 4> kSeriesColours{{{31, 119, 180, 255}, {214, 39, 40, 255}, {44, 160, 44, 255}, {148, 103, 189, 255}}};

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
