// orthoguide evaluate guide: the thesis's accuracy experiments (Tables 3-5) in simulation, printed
// beside the thesis's figures, with strip plots (PNG, drawn in software like nhp's error plot) and
// a CSV of every raw error.
#include "cli_evaluate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli.h"
#include "engine/error.h"
#include "engine/file_io.h"
#include "engine/image.h"
#include "navigation/experiments.h"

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

namespace og::app {
namespace {

using og::cli::UsageError;
using og::nav::ErrorSummary;

/// The thesis's Tables 3 and 4 (mean, SD, max, min in mm, per surgery, then the total) and Table 5.
struct ThesisRow {
  double mean, sd, max, min;
};
constexpr std::array<ThesisRow, 13> kTable3{{{0.57, 0.22, 0.99, 0.19}, {0.50, 0.28, 1.11, 0.09}, {0.48, 0.23, 0.95, 0.13},
                                             {0.55, 0.19, 1.18, 0.30}, {0.45, 0.26, 0.92, 0.05}, {0.49, 0.16, 0.79, 0.24},
                                             {0.39, 0.20, 0.88, 0.11}, {0.49, 0.20, 1.11, 0.12}, {0.39, 0.29, 1.04, 0.07},
                                             {0.39, 0.17, 0.70, 0.03}, {0.46, 0.19, 0.88, 0.12}, {0.51, 0.14, 0.77, 0.32},
                                             {0.47, 0.22, 1.18, 0.03}}};
constexpr std::array<ThesisRow, 13> kTable4{{{1.41, 0.68, 3.14, 0.42}, {1.29, 0.50, 2.44, 0.43}, {1.04, 0.44, 1.84, 0.19},
                                             {1.14, 0.63, 2.77, 0.14}, {1.25, 0.66, 2.87, 0.34}, {1.04, 0.38, 1.95, 0.35},
                                             {0.81, 0.33, 1.69, 0.28}, {1.10, 0.48, 2.38, 0.46}, {0.69, 0.48, 1.96, 0.11},
                                             {1.04, 0.38, 1.75, 0.29}, {0.93, 0.47, 2.10, 0.23}, {0.94, 0.36, 1.70, 0.23},
                                             {1.06, 0.49, 3.14, 0.11}}};  // total SD: 0.4 in the table, 0.49 in the text
constexpr std::array<ThesisRow, 4> kTable5{{{0.23, 0.11, 0.57, 0.06}, {0.24, 0.12, 0.66, 0.07}, {0.34, 0.19, 0.87, 0.08},
                                            {0.54, 0.21, 1.16, 0.06}}};

std::string fmt(const char* f, double a, double b = 0, double c = 0, double d = 0) {
  char buf[128];
  std::snprintf(buf, sizeof buf, f, a, b, c, d);
  return buf;
}

std::string row(const std::string& name, const ErrorSummary& s, const ThesisRow& t) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "  %-22s %4.2f±%4.2f  %4.2f  %4.2f   | %4.2f±%4.2f  %4.2f  %4.2f\n", name.c_str(), s.mean_mm,
                s.sd_mm, s.max_mm, s.min_mm, t.mean, t.sd, t.max, t.min);
  return buf;
}

// ---- plotting: software canvas + stb_truetype, the way nhp/src/plot.cpp draws ----
struct Rgba {
  std::uint8_t r, g, b, a;
};
constexpr Rgba kWhite{255, 255, 255, 255}, kInk{40, 40, 40, 255}, kGrid{225, 225, 225, 255};
constexpr Rgba kBlue{31, 119, 180, 255}, kRed{214, 39, 40, 255}, kOrange{255, 127, 14, 255};

class Canvas {
 public:
  Canvas(int w, int h) {
    image_.width = w;
    image_.height = h;
    image_.rgba.resize(static_cast<size_t>(w) * static_cast<size_t>(h) * 4);
    fill(0, 0, w, h, kWhite);
  }
  Image& image() { return image_; }
  void blend(int x, int y, Rgba c, double alpha = 1.0) {
    if (x < 0 || y < 0 || x >= image_.width || y >= image_.height) return;
    const double a = std::clamp(alpha * c.a / 255.0, 0.0, 1.0);
    std::uint8_t* p = &image_.rgba[(static_cast<size_t>(y) * static_cast<size_t>(image_.width) + static_cast<size_t>(x)) * 4];
    const std::uint8_t src[3] = {c.r, c.g, c.b};
    for (int k = 0; k < 3; ++k) p[k] = static_cast<std::uint8_t>(std::lround(p[k] * (1.0 - a) + src[k] * a));
    p[3] = 255;
  }
  void fill(int x0, int y0, int x1, int y1, Rgba c) {
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) blend(x, y, c);
  }
  void hline(double x0, double x1, double y, Rgba c, int t = 1) {
    const int yi = static_cast<int>(std::lround(y));
    fill(static_cast<int>(x0), yi - t / 2, static_cast<int>(x1), yi - t / 2 + t, c);
  }
  void dashed(double x0, double x1, double y, Rgba c, int t = 2) {
    for (double x = x0; x < x1; x += 10) hline(x, std::min(x + 6, x1), y, c, t);
  }
  void disc(double cx, double cy, double r, Rgba c) {
    for (int y = static_cast<int>(std::floor(cy - r - 1)); y <= static_cast<int>(std::ceil(cy + r + 1)); ++y)
      for (int x = static_cast<int>(std::floor(cx - r - 1)); x <= static_cast<int>(std::ceil(cx + r + 1)); ++x)
        blend(x, y, c, std::clamp(r + 0.5 - std::hypot(x + 0.5 - cx, y + 0.5 - cy), 0.0, 1.0));
  }
  void diamond(double cx, double cy, double r, Rgba c) {
    for (int y = static_cast<int>(cy - r - 1); y <= static_cast<int>(cy + r + 1); ++y)
      for (int x = static_cast<int>(cx - r - 1); x <= static_cast<int>(cx + r + 1); ++x)
        blend(x, y, c, std::clamp(r + 0.5 - (std::fabs(x + 0.5 - cx) + std::fabs(y + 0.5 - cy)), 0.0, 1.0));
  }

 private:
  Image image_;
};

class Font {
 public:
  explicit Font(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "the plot font is missing (install fonts-dejavu-core)");
    data_.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (data_.size() < 12 || !stbtt_InitFont(&info_, data_.data(), 0)) throw IoError(path, "not a TrueType font");
  }
  double width(const std::string& text, double px) const {
    const float scale = stbtt_ScaleForPixelHeight(&info_, static_cast<float>(px));
    double w = 0;
    for (unsigned char ch : text) {
      int adv = 0, lsb = 0;
      stbtt_GetCodepointHMetrics(&info_, ch < 0x80 ? ch : '?', &adv, &lsb);
      w += adv * static_cast<double>(scale);
    }
    return w;
  }
  /// ASCII text (plus ± and °, written as \x01 and \x02) with its baseline at y; align 0 left, 0.5 centre, 1 right.
  void draw(Canvas& cv, const std::string& text, double x, double y, double px, Rgba c, double align = 0) const {
    const float scale = stbtt_ScaleForPixelHeight(&info_, static_cast<float>(px));
    double pen = x - align * width(text, px);
    for (unsigned char ch : text) {
      const int cp = ch < 0x80 ? ch : '?';
      int adv = 0, lsb = 0, w = 0, h = 0, xo = 0, yo = 0;
      stbtt_GetCodepointHMetrics(&info_, cp, &adv, &lsb);
      unsigned char* bm = stbtt_GetCodepointBitmap(&info_, scale, scale, cp, &w, &h, &xo, &yo);
      const int ox = static_cast<int>(std::lround(pen)) + xo, oy = static_cast<int>(std::lround(y)) + yo;
      for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i) cv.blend(ox + i, oy + j, c, bm[j * w + i] / 255.0);
      stbtt_FreeBitmap(bm, nullptr);
      pen += adv * static_cast<double>(scale);
    }
  }

 private:
  std::vector<unsigned char> data_;
  stbtt_fontinfo info_{};
};

constexpr const char* kFont = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";

/// One strip of a strip plot: values, colour, and the thesis's mean (NaN: none).
struct Strip {
  std::vector<double> values;
  Rgba colour;
  double thesis_mean;
};

/// A strip plot of groups of strips: dots (spread over the strip width), our mean as a solid black
/// bar, the thesis's mean as a dashed orange bar with a diamond; y = 3D error in mm from 0.
void write_strip_plot(const std::string& path, const std::string& title, const std::vector<std::string>& group_names,
                      const std::vector<std::vector<Strip>>& groups, const std::vector<std::pair<std::string, Rgba>>& legend) {
  const int W = 1500, H = 760, L = 90, R = 20, T = 80, B = 150;
  Canvas cv(W, H);
  const Font font(kFont);
  double top = 0;
  for (const auto& g : groups)
    for (const auto& s : g) {
      for (double v : s.values) top = std::max(top, v);
      if (std::isfinite(s.thesis_mean)) top = std::max(top, s.thesis_mean);
    }
  const double step = top > 2.5 ? 0.5 : (top > 1.2 ? 0.25 : 0.1);
  const double ymax = std::max(step, std::ceil(top * 1.05 / step) * step);
  const auto ypx = [&](double v) { return T + (ymax - v) / ymax * (H - T - B); };
  for (double t = 0; t <= ymax + 1e-9; t += step) {
    cv.hline(L, W - R, ypx(t), kGrid);
    font.draw(cv, fmt("%.2f", t), L - 10, ypx(t) + 6, 16, kInk, 1.0);
  }
  font.draw(cv, title, W / 2.0, 34, 24, kInk, 0.5);
  // y-axis title, written horizontally above the axis.
  font.draw(cv, "3D error (mm)", 12, T - 14, 17, kInk);
  const double gw = static_cast<double>(W - L - R) / static_cast<double>(groups.size());
  for (size_t g = 0; g < groups.size(); ++g) {
    const double gx = L + gw * static_cast<double>(g);
    const double sw = gw * 0.8 / static_cast<double>(groups[g].size());
    for (size_t si = 0; si < groups[g].size(); ++si) {
      const Strip& s = groups[g][si];
      const double x0 = gx + gw * 0.1 + sw * static_cast<double>(si), x1 = x0 + sw;
      const size_t n = s.values.size();
      for (size_t i = 0; i < n; ++i) {
        // Spread dots over the strip by a fixed pattern (no overplotting of equal values).
        const double f = n > 1 ? static_cast<double>((i * 7) % n) / static_cast<double>(n - 1) : 0.5;
        cv.disc(x0 + sw * (0.2 + 0.6 * f), ypx(s.values[i]), 3.2, Rgba{s.colour.r, s.colour.g, s.colour.b, 170});
      }
      if (n > 0) {
        double m = 0;
        for (double v : s.values) m += v;
        cv.hline(x0 + sw * 0.1, x1 - sw * 0.1, ypx(m / static_cast<double>(n)), kInk, 3);
      }
      if (std::isfinite(s.thesis_mean)) {
        cv.dashed(x0 + sw * 0.05, x1 - sw * 0.05, ypx(s.thesis_mean), kOrange, 3);
        cv.diamond(x1 - sw * 0.05, ypx(s.thesis_mean), 6, kOrange);
      }
    }
    // Group label: split "X direction (+3mm)" into two lines.
    const std::string& name = group_names[g];
    const auto cut = name.find(" (");
    font.draw(cv, name.substr(0, cut), gx + gw / 2, H - B + 26, 16, kInk, 0.5);
    if (cut != std::string::npos) font.draw(cv, name.substr(cut + 1), gx + gw / 2, H - B + 46, 16, kInk, 0.5);
  }
  cv.fill(L - 1, T, L + 1, H - B + 1, kInk);
  cv.hline(L, W - R, H - B, kInk, 2);
  // Legend.
  double lx = L + 10;
  const double ly = H - 50;
  for (const auto& [label, colour] : legend) {
    cv.disc(lx + 6, ly - 6, 5, colour);
    font.draw(cv, label, lx + 18, ly, 16, kInk);
    lx += font.width(label, 16) + 48;
  }
  cv.hline(lx, lx + 26, ly - 6, kInk, 3);
  font.draw(cv, "our mean", lx + 32, ly, 16, kInk);
  lx += font.width("our mean", 16) + 60;
  cv.dashed(lx, lx + 26, ly - 6, kOrange, 3);
  cv.diamond(lx + 26, ly - 6, 6, kOrange);
  font.draw(cv, "thesis mean (Tables 3-5)", lx + 40, ly, 16, kInk);
  write_png(cv.image(), path);
}

std::vector<double> norms_of(const std::vector<og::nav::ErrorReading>& r, int group, bool conventional) {
  std::vector<double> v;
  for (const auto& e : r)
    if (e.group == group) v.push_back((conventional ? e.conventional_mm : e.system_mm).norm());
  return v;
}

nlohmann::json summary_json(const ErrorSummary& s) {
  return {{"n", s.n},
          {"mean_mm", s.mean_mm},
          {"sd_mm", s.sd_mm},
          {"min_mm", s.min_mm},
          {"max_mm", s.max_mm},
          {"abs_mean_mm", {s.abs_mean_mm.x(), s.abs_mean_mm.y(), s.abs_mean_mm.z()}},
          {"abs_sd_mm", {s.abs_sd_mm.x(), s.abs_sd_mm.y(), s.abs_sd_mm.z()}},
          {"rms_mm", {s.rms_mm.x(), s.rms_mm.y(), s.rms_mm.z()}},
          {"rms_3d_mm", s.rms_3d_mm}};
}

nlohmann::json thesis_json(const ThesisRow& t) { return {{"mean_mm", t.mean}, {"sd_mm", t.sd}, {"max_mm", t.max}, {"min_mm", t.min}}; }

}  // namespace

int cmd_evaluate(int argc, char** argv) {
  if (argc < 3 || std::string(argv[2]) != "guide")
    throw UsageError("usage: orthoguide evaluate guide [--seed N] [--out DIR] [--json]");
  const auto a = og::cli::parse(argc, argv, 3, {"json"}, {"seed", "out"});
  if (!a.positional.empty()) throw UsageError(std::string("unexpected argument '").append(a.positional[0]).append("'"));
  og::nav::ExperimentOptions o;
  if (auto s = a.number("seed", 0, 9007199254740992.0)) {
    if (*s != std::floor(*s)) throw UsageError("--seed must be a whole number");
    o.seed = static_cast<std::uint64_t>(*s);
  }
  const std::string out = a.value("out").value_or("orthoguide-out/evaluate-guide");
  if (out.empty()) throw UsageError("--out needs a folder");
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) throw IoError(out, std::string("cannot create the folder: ").append(ec.message()));

  const auto simple = og::nav::run_simple_condition(o);
  const auto clinical = og::nav::run_clinical_condition(o);
  const auto& nm = o.noise;

  // CSV of every raw error.
  std::ostringstream csv;
  csv << "condition,group,group_name,point,measurement,system_dx_mm,system_dy_mm,system_dz_mm,system_3d_mm,"
         "conventional_dx_mm,conventional_dy_mm,conventional_dz_mm,conventional_3d_mm\n";
  char line[512];
  for (const auto& e : simple.readings) {
    std::snprintf(line, sizeof line, "simple,%d,%s,%d,%d,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f\n", e.group,
                  simple.surgeries[static_cast<size_t>(e.group)].name.c_str(), e.point, e.measurement, e.system_mm.x(),
                  e.system_mm.y(), e.system_mm.z(), e.system_mm.norm(), e.conventional_mm.x(), e.conventional_mm.y(),
                  e.conventional_mm.z(), e.conventional_mm.norm());
    csv << line;
  }
  for (const auto& e : clinical.readings) {
    std::snprintf(line, sizeof line, "clinical,%d,case %d,%d,%d,%.6f,%.6f,%.6f,%.6f,,,,\n", e.group, e.group + 1, e.point,
                  e.measurement, e.system_mm.x(), e.system_mm.y(), e.system_mm.z(), e.system_mm.norm());
    csv << line;
  }
  const std::string csv_path = (std::filesystem::path(out) / "errors.csv").string();
  write_file_atomic(csv_path, csv.str());

  // Plots.
  std::vector<std::string> names;
  std::vector<std::vector<Strip>> groups;
  for (size_t g = 0; g < simple.surgeries.size(); ++g) {
    names.push_back(simple.surgeries[g].name);
    const double tm3 = g < 12 ? kTable3[g].mean : NAN, tm4 = g < 12 ? kTable4[g].mean : NAN;
    groups.push_back({{norms_of(simple.readings, static_cast<int>(g), false), kBlue, tm3},
                      {norms_of(simple.readings, static_cast<int>(g), true), kRed, tm4}});
  }
  const std::string png_simple = (std::filesystem::path(out) / "simple-condition.png").string();
  write_strip_plot(png_simple,
                   "Simple condition: 3D error per surgery, " + std::to_string(o.fiducials) + " fiducials x " +
                       std::to_string(o.measurements) + " measurements (seed " + std::to_string(o.seed) + ")",
                   names, groups, {{"system (guide)", kBlue}, {"conventional (probe)", kRed}});
  names.clear();
  groups.clear();
  for (size_t c = 0; c < clinical.cases.size(); ++c) {
    names.push_back("Case " + std::to_string(c + 1));
    groups.push_back({{norms_of(clinical.readings, static_cast<int>(c), false), kBlue, kTable5[3].mean}});
  }
  const std::string png_clinical = (std::filesystem::path(out) / "clinical-condition.png").string();
  write_strip_plot(png_clinical,
                   "Clinical condition: 3D error per model-surgery case, " + std::to_string(o.clinical_landmarks) +
                       " landmarks x " + std::to_string(o.measurements) + " measurements (seed " + std::to_string(o.seed) + ")",
                   names, groups, {{"system (guide)", kBlue}});

  if (a.flag("json")) {
    nlohmann::json j;
    j["seed"] = o.seed;
    j["noise"] = {{"tracker_marker_rms_mm", nm.tracker_marker_rms_mm}, {"probe_pointing_rms_mm", nm.probe_pointing_rms_mm},
                  {"ct_voxel_mm", nm.ct_voxel_mm}, {"hand_translation_sd_mm", nm.hand_translation_sd_mm},
                  {"hand_rotation_sd_deg", nm.hand_rotation_sd_deg}, {"guide_threshold_mm", nm.guide_threshold_mm}};
    for (size_t g = 0; g < simple.surgeries.size(); ++g) {
      const auto& s = simple.surgeries[g];
      j["simple"]["surgeries"].push_back({{"name", s.name}, {"attempts", s.attempts}, {"system", summary_json(s.system)},
                                          {"conventional", summary_json(s.conventional)},
                                          {"t", s.t_test.t}, {"df", s.t_test.df}, {"p", s.t_test.p_two_sided},
                                          {"thesis_table3", thesis_json(kTable3[g % 12])}, {"thesis_table4", thesis_json(kTable4[g % 12])}});
    }
    j["simple"]["system_total"] = summary_json(simple.system_total);
    j["simple"]["conventional_total"] = summary_json(simple.conventional_total);
    j["simple"]["t_test"] = {{"t", simple.t_test.t}, {"df", simple.t_test.df}, {"p", simple.t_test.p_two_sided}};
    for (const auto& [key, an] : {std::pair{"anova_system", simple.anova_system}, std::pair{"anova_conventional", simple.anova_conventional}})
      j["simple"][key] = {{"f", an.f}, {"df_between", an.df_between}, {"df_within", an.df_within}, {"p", an.p}};
    j["clinical"]["total"] = summary_json(clinical.total);
    j["clinical"]["thesis_table5"] = {{"x", thesis_json(kTable5[0])}, {"y", thesis_json(kTable5[1])},
                                      {"z", thesis_json(kTable5[2])}, {"rms", thesis_json(kTable5[3])}};
    j["files"] = {csv_path, png_simple, png_clinical};
    std::cout << j.dump(2) << "\n";
    return 0;
  }

  std::cout << "Accuracy experiments in simulation (thesis §3.9-3.10, Tables 3-5), seed " << o.seed << "\n\n"
            << "Noise models:\n"
            << fmt("  tracker: each marker centre off by isotropic Gaussian noise, %.2f mm 3D RMS (NDI's published\n", nm.tracker_marker_rms_mm)
            << "           Polaris Vicra/Spectra volumetric accuracy, 0.25 mm RMS); tool pose = rigid fit of 4 markers\n"
            << fmt("  probe:   tip of the tracked probe (150 mm lever arm) + pointing error %.2f mm 3D RMS (seating on a 1 mm sphere)\n", nm.probe_pointing_rms_mm)
            << fmt("  CT:      fiducial centroid uniform within a %.2f mm voxel per axis (SD %.3f mm)\n", nm.ct_voxel_mm, nm.ct_voxel_mm / std::sqrt(12.0))
            << fmt("  surgeon: each placement off the plan by N(0, %.2f mm) per axis and N(0, %.2f deg) per axis; re-places\n", nm.hand_translation_sd_mm, nm.hand_rotation_sd_deg)
            << fmt("           until the guide shows every fiducial < %.2f mm (at most %.0f attempts)\n\n", nm.guide_threshold_mm, nm.max_attempts);
  std::cout << "Simple condition: 12 surgeries x " << o.fiducials << " fiducials x " << o.measurements
            << " measurements; 3D error, ours | thesis\n";
  for (int k = 0; k < 2; ++k) {
    std::cout << (k == 0 ? "System error (guide)            vs thesis Table 3\n" : "Conventional error (probe)      vs thesis Table 4\n")
              << "  movement               mean±SD    max   min    | mean±SD    max   min   (mm)\n";
    for (size_t g = 0; g < simple.surgeries.size(); ++g) {
      const auto& s = simple.surgeries[g];
      std::cout << row(s.name, k == 0 ? s.system : s.conventional, (k == 0 ? kTable3 : kTable4)[g % 12]);
    }
    std::cout << row("Total average", k == 0 ? simple.system_total : simple.conventional_total, (k == 0 ? kTable3 : kTable4)[12]) << "\n";
  }
  std::cout << "Per-axis RMS (mm), all surgeries: system "
            << fmt("x %.2f y %.2f z %.2f", simple.system_total.rms_mm.x(), simple.system_total.rms_mm.y(), simple.system_total.rms_mm.z())
            << "; conventional "
            << fmt("x %.2f y %.2f z %.2f", simple.conventional_total.rms_mm.x(), simple.conventional_total.rms_mm.y(),
                   simple.conventional_total.rms_mm.z())
            << "\n\nStudent t-test, system vs conventional 3D error (thesis: p < 0.01 in every surgery):\n";
  for (const auto& s : simple.surgeries)
    std::cout << "  " << s.name << fmt(": t = %.2f, df = %.0f, p = %.2g\n", s.t_test.t, s.t_test.df, s.t_test.p_two_sided);
  std::cout << fmt("  all: t = %.2f, df = %.0f, p = %.2g\n", simple.t_test.t, simple.t_test.df, simple.t_test.p_two_sided)
            << "One-way ANOVA across the 12 surgeries (thesis: system p > 0.05, conventional p < 0.05):\n"
            << fmt("  system:       F(%.0f, %.0f) = %.3f, p = %.3g\n", simple.anova_system.df_between, simple.anova_system.df_within,
                   simple.anova_system.f, simple.anova_system.p)
            << fmt("  conventional: F(%.0f, %.0f) = %.3f, p = %.3g\n\n", simple.anova_conventional.df_between,
                   simple.anova_conventional.df_within, simple.anova_conventional.f, simple.anova_conventional.p);
  const auto& t = clinical.total;
  std::cout << "Clinical condition: " << o.clinical_cases << " cases x " << o.clinical_landmarks << " landmarks x "
            << o.measurements << " measurements, ours | thesis Table 5\n"
            << "  axis        mean±SD    max   min    | mean±SD    max   min   (mm)\n";
  std::vector<std::array<double, 3>> ax(3);
  for (int k = 0; k < 3; ++k) {
    double mx = 0, mn = INFINITY;
    for (const auto& e : clinical.readings) {
      mx = std::max(mx, std::fabs(e.system_mm[k]));
      mn = std::min(mn, std::fabs(e.system_mm[k]));
    }
    char buf[256];
    std::snprintf(buf, sizeof buf, "  |%c| error   %4.2f±%4.2f  %4.2f  %4.2f   | %4.2f±%4.2f  %4.2f  %4.2f\n", "xyz"[k],
                  t.abs_mean_mm[k], t.abs_sd_mm[k], mx, mn, kTable5[static_cast<size_t>(k)].mean,
                  kTable5[static_cast<size_t>(k)].sd, kTable5[static_cast<size_t>(k)].max, kTable5[static_cast<size_t>(k)].min);
    std::cout << buf;
  }
  char buf[256];
  std::snprintf(buf, sizeof buf, "  3D error    %4.2f±%4.2f  %4.2f  %4.2f   | %4.2f±%4.2f  %4.2f  %4.2f  (thesis: \"RMS error\")\n",
                t.mean_mm, t.sd_mm, t.max_mm, t.min_mm, kTable5[3].mean, kTable5[3].sd, kTable5[3].max, kTable5[3].min);
  std::cout << buf << fmt("  RMS of the 3D error: %.2f mm\n\n", t.rms_3d_mm) << "wrote " << csv_path << "\n      " << png_simple
            << "\n      " << png_clinical << "\n";
  return 0;
}

}  // namespace og::app
