#pragma once
// A small software canvas for the figures the program writes (the NHP evaluation's error plot,
// the guide experiments' strip plots): RGBA pixels with alpha blending, anti-aliased discs, and
// text through stb_truetype. Lengths are pixels; y grows downward.
#include <cstdint>
#include <memory>
#include <string>

#include "engine/image.h"

namespace og::plot {

/// An 8-bit colour with alpha (a = 255: opaque).
struct Rgba {
  std::uint8_t r, g, b, a;
};

/// Debian's fonts-dejavu-core sans font, the plots' default.
inline constexpr const char* kDefaultFontPath = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// An RGBA image to draw on, filled with `background` at creation.
class Canvas {
 public:
  Canvas(int width_px, int height_px, Rgba background = Rgba{255, 255, 255, 255});
  Image& image() { return image_; }
  int width() const { return image_.width; }
  int height() const { return image_.height; }

  /// Blends colour c with coverage `alpha` (0..1) times c.a into pixel (x, y); outside: nothing.
  void blend(int x, int y, Rgba c, double alpha = 1.0);
  /// Fills [x0, x1) x [y0, y1).
  void fill_rect(int x0, int y0, int x1, int y1, Rgba c);
  /// A horizontal line from x0 to x1 whose top row is y, `thickness` rows.
  void hline(int x0, int x1, int y, Rgba c, int thickness = 1) { fill_rect(x0, y, x1, y + thickness, c); }
  /// A vertical line from y0 to y1 whose left column is x, `thickness` columns.
  void vline(int x, int y0, int y1, Rgba c, int thickness = 1) { fill_rect(x, y0, x + thickness, y1, c); }
  /// A horizontal line centred on row y (rounded), `thickness` rows.
  void hline_centred(double x0, double x1, double y, Rgba c, int thickness = 1);
  /// The same, dashed (6 px on, 4 px off).
  void dashed_hline_centred(double x0, double x1, double y, Rgba c, int thickness = 2);
  /// Anti-aliased filled disc of radius r centred at (cx, cy).
  void disc(double cx, double cy, double r, Rgba c);
  /// Anti-aliased filled diamond (a square turned 45 degrees) of half-diagonal r.
  void diamond(double cx, double cy, double r, Rgba c);

 private:
  Image image_;
};

/// A TrueType font read from a file (UTF-8 text; characters it lacks draw as nothing).
class Font {
 public:
  /// Throws og::IoError(path, ...) when the file is missing or is not a TrueType/OpenType font
  /// (its sfnt header is checked before stb_truetype, which trusts its input, sees it).
  explicit Font(const std::string& path = kDefaultFontPath);
  ~Font();
  Font(const Font&) = delete;
  Font& operator=(const Font&) = delete;
  /// Width of `text` in pixels at height `px`.
  double width(const std::string& text, double px) const;
  /// Draws `text` with its baseline at y, starting at x; align: 0 left, 0.5 centre, 1 right.
  void draw(Canvas& canvas, const std::string& text, double x, double y_baseline, double px, Rgba c,
            double align = 0) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A "nice" tick step (1, 2 or 5 times a power of ten) giving about `target` intervals over `range`.
double nice_step(double range, int target);
/// `v` with as many decimals as `step` needs ("0" for values within step * 1e-6 of zero).
std::string tick_label(double v, double step);

}  // namespace og::plot
