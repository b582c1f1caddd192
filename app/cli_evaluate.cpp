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
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli.h"
#include "engine/error.h"
#include "engine/file_io.h"
#include "engine/image.h"
#include "navigation/experiments.h"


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

constexpr og::plot::Rgba kBlue{31, 119, 180, 255}, kRed{214, 39, 40, 255}, kGreen{44, 160, 44, 255};  // system, conventional, true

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
    throw UsageError("usage: orthoguide evaluate guide [--seed N] [--model realistic|worst-case] [--out DIR] [--json]");
  const auto a = og::cli::parse(argc, argv, 3, {"json"}, {"seed", "out", "model"});
  if (!a.positional.empty()) throw UsageError(std::string("unexpected argument '").append(a.positional[0]).append("'"));
  og::nav::ExperimentOptions o;
  const std::string model = a.value("model").value_or("realistic");
  if (model == "worst-case") o.noise = og::nav::NoiseModel::worst_case();
  else if (model != "realistic") throw UsageError("--model must be realistic or worst-case, not '" + model + "'");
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
  const auto budget = og::nav::error_budget(o);
  const auto& nm = o.noise;
  const bool realistic = nm.tracker == og::nav::TrackerModel::Realistic;

  // CSV of every raw error.
  std::ostringstream csv;
  csv << "condition,group,group_name,point,measurement,system_dx_mm,system_dy_mm,system_dz_mm,system_3d_mm,"
         "conventional_dx_mm,conventional_dy_mm,conventional_dz_mm,conventional_3d_mm,true_dx_mm,true_dy_mm,true_dz_mm,true_3d_mm\n";
  char line[640];
  for (const auto& e : simple.readings) {
    std::snprintf(line, sizeof line, "simple,%d,%s,%d,%d,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f\n", e.group,
                  simple.surgeries[static_cast<size_t>(e.group)].name.c_str(), e.point, e.measurement, e.system_mm.x(),
                  e.system_mm.y(), e.system_mm.z(), e.system_mm.norm(), e.conventional_mm.x(), e.conventional_mm.y(),
                  e.conventional_mm.z(), e.conventional_mm.norm(), e.true_mm.x(), e.true_mm.y(), e.true_mm.z(), e.true_mm.norm());
    csv << line;
  }
  for (const auto& e : clinical.readings) {
    std::snprintf(line, sizeof line, "clinical,%d,case %d,%d,%d,%.6f,%.6f,%.6f,%.6f,,,,,%.6f,%.6f,%.6f,%.6f\n", e.group, e.group + 1,
                  e.point, e.measurement, e.system_mm.x(), e.system_mm.y(), e.system_mm.z(), e.system_mm.norm(), e.true_mm.x(),
                  e.true_mm.y(), e.true_mm.z(), e.true_mm.norm());
    csv << line;
  }
  const std::string csv_path = (std::filesystem::path(out) / "errors.csv").string();
  write_file_atomic(csv_path, csv.str());

  // Plots.
  std::vector<std::string> names;
  std::vector<std::vector<og::nav::PlotStrip>> groups;
  for (size_t g = 0; g < simple.surgeries.size(); ++g) {
    names.push_back(simple.surgeries[g].name);
    const double tm3 = g < 12 ? kTable3[g].mean : NAN, tm4 = g < 12 ? kTable4[g].mean : NAN;
    groups.push_back({{norms_of(simple.readings, static_cast<int>(g), false), kBlue, tm3},
                      {norms_of(simple.readings, static_cast<int>(g), true), kRed, tm4}});
  }
  const std::string png_simple = (std::filesystem::path(out) / "simple-condition.png").string();
  og::nav::write_strip_plot(png_simple,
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
  og::nav::write_strip_plot(png_clinical,
                   "Clinical condition: 3D error per model-surgery case, " + std::to_string(o.clinical_landmarks) +
                       " landmarks x " + std::to_string(o.measurements) + " measurements (seed " + std::to_string(o.seed) + ")",
                   names, groups, {{"system (guide)", kBlue}});

  // The error budget's bar chart.
  std::vector<std::string> sources;
  std::vector<std::vector<double>> bars;
  for (const auto& b : budget) {
    sources.push_back(b.source);
    bars.push_back({b.system.mean_mm, b.truth.mean_mm, b.conventional.mean_mm});
  }
  const std::string png_budget = (std::filesystem::path(out) / "error-budget.png").string();
  og::nav::write_bar_chart(png_budget,
                           std::string("Error budget, simple condition (") + og::nav::tracker_model_name(nm.tracker) +
                               " tracker, seed " + std::to_string(o.seed) + "): each source alone, then all together",
                           sources, bars, {{"system (the guide's own figure)", kBlue}, {"true (simulation only)", kGreen},
                                           {"conventional (probe)", kRed}});
  const int frames = nm.hold_frames();
  char readings[320];
  std::snprintf(readings, sizeof readings,
                "Readings: captures, probe points and the final measurements are hold-still means over %.2f s (%d frames at %.0f Hz),\n"
                "          as the guidance session takes them; the surgeon places the maxilla on live single frames.\n",
                nm.hold_window_s, frames, nm.frame_rate_hz);
  const std::string readings_line =
      nm.hold_window_s > 0 ? std::string(readings)
                           : std::string("Readings: every capture, probe point and measurement from one frame (as the thesis's system took them).\n");

  if (a.flag("json")) {
    nlohmann::json j;
    j["seed"] = o.seed;
    j["noise"] = {{"model", og::nav::tracker_model_name(nm.tracker)},
                  {"jitter_rms_mm", nm.jitter_rms_mm}, {"systematic_rms_mm", nm.systematic_rms_mm},
                  {"tracker_marker_rms_mm", nm.tracker_marker_rms_mm}, {"registration_fle_mm", nm.registration_fle_mm},
                  {"probe_pointing_rms_mm", nm.probe_pointing_rms_mm},
                  {"ct_voxel_mm", nm.ct_voxel_mm}, {"hand_translation_sd_mm", nm.hand_translation_sd_mm},
                  {"hand_rotation_sd_deg", nm.hand_rotation_sd_deg}, {"guide_threshold_mm", nm.guide_threshold_mm}};
    j["readings"] = {{"hold_window_s", nm.hold_window_s}, {"frames", frames}, {"frame_rate_hz", nm.frame_rate_hz}};
    for (const auto& b : budget)
      j["budget"].push_back({{"source", b.source}, {"parameter", b.parameter}, {"system", summary_json(b.system)},
                             {"true", summary_json(b.truth)}, {"conventional", summary_json(b.conventional)}});
    for (size_t g = 0; g < simple.surgeries.size(); ++g) {
      const auto& s = simple.surgeries[g];
      j["simple"]["surgeries"].push_back({{"name", s.name}, {"attempts", s.attempts}, {"system", summary_json(s.system)},
                                          {"conventional", summary_json(s.conventional)}, {"true", summary_json(s.truth)},
                                          {"t", s.t_test.t}, {"df", s.t_test.df}, {"p", s.t_test.p_two_sided},
                                          {"thesis_table3", thesis_json(kTable3[g % 12])}, {"thesis_table4", thesis_json(kTable4[g % 12])}});
    }
    j["simple"]["system_total"] = summary_json(simple.system_total);
    j["simple"]["conventional_total"] = summary_json(simple.conventional_total);
    j["simple"]["true_total"] = summary_json(simple.true_total);
    j["simple"]["t_test"] = {{"t", simple.t_test.t}, {"df", simple.t_test.df}, {"p", simple.t_test.p_two_sided}};
    for (const auto& [key, an] : {std::pair{"anova_system", simple.anova_system}, std::pair{"anova_conventional", simple.anova_conventional}})
      j["simple"][key] = {{"f", an.f}, {"df_between", an.df_between}, {"df_within", an.df_within}, {"p", an.p}};
    j["clinical"]["total"] = summary_json(clinical.total);
    j["clinical"]["true_total"] = summary_json(clinical.true_total);
    j["clinical"]["thesis_table5"] = {{"x", thesis_json(kTable5[0])}, {"y", thesis_json(kTable5[1])},
                                      {"z", thesis_json(kTable5[2])}, {"rms", thesis_json(kTable5[3])}};
    j["files"] = {csv_path, png_simple, png_clinical, png_budget};
    std::cout << j.dump(2) << "\n";
    return 0;
  }

  std::cout << "Accuracy experiments in simulation (thesis §3.9-3.10, Tables 3-5), seed " << o.seed << ", "
            << og::nav::tracker_model_name(nm.tracker) << " tracker model\n\n"
            << "Noise models (docs/navigation.md cites each figure):\n";
  if (realistic)
    std::cout << fmt("  tracker: each marker centre off by jitter, %.2f mm 3D RMS, new every frame (IR trackers' QA), plus\n", nm.jitter_rms_mm)
              << fmt("           a smooth systematic field, %.2f mm RMS over a 500 mm volume (NDI Polaris volumetric accuracy),\n", nm.systematic_rms_mm)
              << "           drawn once per surgery; tool pose = rigid fit of 4 markers (88 mm span)\n";
  else
    std::cout << fmt("  tracker: each marker centre off by isotropic Gaussian noise, %.2f mm 3D RMS, new every frame (worst case:\n", nm.tracker_marker_rms_mm)
              << "           NDI's published Polaris Vicra/Spectra volumetric accuracy, 0.25 mm RMS); tool pose = rigid fit of 4 markers\n";
  std::cout << fmt("  probe:   tip of the tracked probe (150 mm lever arm) + pointing error %.2f mm 3D RMS on the evaluation fiducials,\n", nm.probe_pointing_rms_mm)
            << fmt("           %.2f mm on the registration fiducials (seating on a 1 mm sphere)\n", nm.registration_fle_mm)
            << fmt("  CT:      fiducial centroid uniform within a %.2f mm voxel per axis (SD %.3f mm)\n", nm.ct_voxel_mm, nm.ct_voxel_mm / std::sqrt(12.0))
            << fmt("  surgeon: each placement off the plan by N(0, %.2f mm) per axis and N(0, %.2f deg) per axis; re-places\n", nm.hand_translation_sd_mm, nm.hand_rotation_sd_deg)
            << fmt("           until the guide shows every fiducial < %.2f mm (at most %.0f attempts)\n", nm.guide_threshold_mm, nm.max_attempts)
            << readings_line << "\n"
            << "Errors: system = what the guide itself shows at the end, shown - planned (thesis §9); true = the fiducial's\n"
            << "true final position - planned (only a simulation knows it); conventional = probed displacement - planned.\n\n";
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
  std::cout << fmt("True error (simulation only), all surgeries: %.2f±%.2f mm, max %.2f mm (the thesis could not measure it)\n\n",
                   simple.true_total.mean_mm, simple.true_total.sd_mm, simple.true_total.max_mm);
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
  std::cout << buf << fmt("  RMS of the 3D error: %.2f mm; true error %.2f±%.2f mm (the plan transferred through the\n", t.rms_3d_mm,
                          clinical.true_total.mean_mm, clinical.true_total.sd_mm)
            << "  CT-to-articulator registration, against where the cast really is)\n\n";
  std::cout << "Error budget, simple condition: each source alone (every other figure 0), then all together;\n"
            << "mean±SD of the 3D error (mm)\n"
            << "  source                           figure                                             system      true        conventional\n";
  for (const auto& b : budget) {
    char r[320];
    std::snprintf(r, sizeof r, "  %-32s %-50s %4.2f±%4.2f   %4.2f±%4.2f   %4.2f±%4.2f\n", b.source.c_str(), b.parameter.c_str(),
                  b.system.mean_mm, b.system.sd_mm, b.truth.mean_mm, b.truth.sd_mm, b.conventional.mean_mm, b.conventional.sd_mm);
    std::cout << r;
  }
  std::cout << "\nwrote " << csv_path << "\n      " << png_simple << "\n      " << png_clinical << "\n      " << png_budget << "\n";
  return 0;
}

}  // namespace og::app
