// The phantom evaluation: roll/pitch/yaw decomposition (Eigen's AngleAxis as the reference), the
// phantom frame of known markers, the error of a known reorientation, the thesis's Tables 1 and 2
// (statistics against mpmath, 30 digits), the text/JSON reports and the error plot.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <sstream>

#include "../engine/test_support.h"
#include "engine/error.h"
#include "engine/image.h"
#include "nhp/evaluation.h"
#include "nhp/nhp_frame.h"

using namespace og::nhp;

namespace {

constexpr double kRad = std::numbers::pi / 180.0;

Eigen::Matrix3d reference_rotation(double roll_deg, double pitch_deg, double yaw_deg) {
  // Rz(yaw) Rx(pitch) Ry(roll), written out from the elementary matrices.
  const double a = pitch_deg * kRad, b = roll_deg * kRad, c = yaw_deg * kRad;
  Eigen::Matrix3d Rz, Rx, Ry;
  Rz << std::cos(c), -std::sin(c), 0, std::sin(c), std::cos(c), 0, 0, 0, 1;
  Rx << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  Ry << std::cos(b), 0, std::sin(b), 0, 1, 0, -std::sin(b), 0, std::cos(b);
  return Rz * Rx * Ry;
}

struct ThesisTable {
  ErrorSeries series;
  RollPitchYaw printed_mean, printed_sd;
};

std::vector<ThesisTable> load_thesis_tables() {
  const std::string path = std::string(OG_SOURCE_DIR) + "/assets/nhp/thesis_tables.csv";
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  std::vector<ThesisTable> tables(2);
  tables[0].series.name = "observer 1 (Table 1)";
  tables[1].series.name = "observer 2 (Table 2)";
  std::string line;
  bool header = true;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (header) {
      header = false;
      continue;
    }
    std::stringstream ss(line);
    std::string table, row, r, p, y;
    std::getline(ss, table, ',');
    std::getline(ss, row, ',');
    std::getline(ss, r, ',');
    std::getline(ss, p, ',');
    std::getline(ss, y, ',');
    const RollPitchYaw v{std::stod(r), std::stod(p), std::stod(y)};
    auto& t = tables.at(static_cast<size_t>(std::stoi(table) - 1));
    if (row == "mean") t.printed_mean = v;
    else if (row == "sd") t.printed_sd = v;
    else t.series.errors.push_back(v);
  }
  return tables;
}

double axis_of(const RollPitchYaw& v, size_t a) { return a == 0 ? v.roll_deg : a == 1 ? v.pitch_deg : v.yaw_deg; }

}  // namespace

TEST(NhpEvaluation, RollPitchYawRoundTrip) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-179, 179), pitch(-89, 89);
  for (int i = 0; i < 200; ++i) {
    const double r = angle(rng), p = pitch(rng), y = angle(rng);
    const auto got = roll_pitch_yaw_deg(reference_rotation(r, p, y));
    EXPECT_NEAR(got.roll_deg, r, 1e-9);
    EXPECT_NEAR(got.pitch_deg, p, 1e-9);
    EXPECT_NEAR(got.yaw_deg, y, 1e-9);
    EXPECT_LT((rotation_from_roll_pitch_yaw({r, p, y}) - reference_rotation(r, p, y)).norm(), 1e-12);
  }
  EXPECT_THROW(roll_pitch_yaw_deg(Eigen::Matrix3d::Identity() * 2), og::ArgumentError);
  EXPECT_THROW(roll_pitch_yaw_deg(Eigen::Vector3d(-1, 1, 1).asDiagonal().toDenseMatrix()), og::ArgumentError);
}

TEST(NhpEvaluation, RollPitchYawSigns) {
  // Positive roll tilts superior toward the patient's right (+x); positive pitch turns anterior (+y)
  // superior; positive yaw turns anterior toward the patient's left (-x).
  EXPECT_GT((rotation_from_roll_pitch_yaw({5, 0, 0}) * Eigen::Vector3d::UnitZ()).x(), 0.08);
  EXPECT_GT((rotation_from_roll_pitch_yaw({0, 5, 0}) * Eigen::Vector3d::UnitY()).z(), 0.08);
  EXPECT_LT((rotation_from_roll_pitch_yaw({0, 0, 5}) * Eigen::Vector3d::UnitY()).x(), -0.08);
}

TEST(NhpEvaluation, MatchesNhpFrameDecomposition) {
  // Same convention as nhp_frame.h (written separately): both decompositions agree.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> angle(-170, 170), pitch(-85, 85);
  for (int i = 0; i < 50; ++i) {
    const Eigen::Matrix3d R = reference_rotation(angle(rng), pitch(rng), angle(rng));
    const auto mine = roll_pitch_yaw_deg(R);
    const auto theirs = decompose_head_angles(R);
    EXPECT_NEAR(mine.roll_deg, theirs.roll_deg, 1e-9);
    EXPECT_NEAR(mine.pitch_deg, theirs.pitch_deg, 1e-9);
    EXPECT_NEAR(mine.yaw_deg, theirs.yaw_deg, 1e-9);
  }
}

TEST(NhpEvaluation, PhantomFrameOfKnownMarkers) {
  // An orthonormal base (a, b, c) rotated 30 deg about (1, 2, 3); m2 is not orthogonal to m0-m1.
  const Eigen::Matrix3d Q = Eigen::AngleAxisd(30 * kRad, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d a = Q.col(0), b = Q.col(1), c = Q.col(2), m0(10, -20, 300);
  const std::array<Eigen::Vector3d, 4> m{m0, m0 + 60 * a, m0 + 50 * b + 7 * a, m0 + 60 * a + 50 * b + 0.4 * c};
  const auto f = phantom_frame(m);
  EXPECT_LT((f.T_ct_phantom.linear() - Q).norm(), 1e-12);
  EXPECT_LT((f.T_ct_phantom.translation() - m0).norm(), 1e-12);
  EXPECT_NEAR(f.m3_off_plane_mm, 0.4, 1e-12);
  EXPECT_LT((f.T_ct_phantom * Eigen::Vector3d(60, 0, 0) - m[1]).norm(), 1e-11);  // phantom -> CT

  EXPECT_THROW(phantom_frame({m0, m0, m[2], m[3]}), og::ArgumentError);
  EXPECT_THROW(phantom_frame({m0, m[1], m0 + 2 * (m[1] - m0), m[3]}), og::ArgumentError);
  EXPECT_THROW(phantom_frame({m0, m[1], m[2], Eigen::Vector3d(NAN, 0, 0)}), og::ArgumentError);
}

TEST(NhpEvaluation, PhantomErrorOfKnownReorientation) {
  // A phantom placed arbitrarily in the CT; an NHP rotation that leaves it off by known angles.
  const Eigen::Matrix3d R_nhp_ct_true =
      Eigen::AngleAxisd(2.0, Eigen::Vector3d(-0.3, 0.8, 0.5).normalized()).toRotationMatrix();
  for (const RollPitchYaw truth : {RollPitchYaw{0.22, -0.34, 0.13}, RollPitchYaw{-3, 10, 45}, RollPitchYaw{0, 0, 0}}) {
    const Eigen::Matrix3d R_ct_phantom = R_nhp_ct_true.transpose() * reference_rotation(truth.roll_deg, truth.pitch_deg, truth.yaw_deg);
    const Eigen::Vector3d o(-40, 120, -600);
    const std::array<Eigen::Vector3d, 4> markers{o, o + R_ct_phantom * Eigen::Vector3d(80, 0, 0),
                                                 o + R_ct_phantom * Eigen::Vector3d(0, 70, 0),
                                                 o + R_ct_phantom * Eigen::Vector3d(80, 70, 0)};
    const auto e = phantom_error_deg(R_nhp_ct_true, phantom_frame(markers));
    EXPECT_NEAR(e.roll_deg, truth.roll_deg, 1e-9);
    EXPECT_NEAR(e.pitch_deg, truth.pitch_deg, 1e-9);
    EXPECT_NEAR(e.yaw_deg, truth.yaw_deg, 1e-9);
  }
  // A phantom on the CT's anatomical axes: the error is nhp_frame.h's head angles.
  const Eigen::Matrix3d R_cam_ct = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  const Eigen::Vector3d o(0, 0, 0);
  const std::array<Eigen::Vector3d, 4> on_ct{o, Eigen::Vector3d(-80, 0, 0), Eigen::Vector3d(0, -70, 0),
                                             Eigen::Vector3d(-80, -70, 0)};
  const auto e = phantom_error_deg(R_nhp_ct(R_cam_ct), phantom_frame(on_ct));
  const auto h = nhp_angles(R_cam_ct);
  EXPECT_NEAR(e.roll_deg, h.roll_deg, 1e-9);
  EXPECT_NEAR(e.pitch_deg, h.pitch_deg, 1e-9);
  EXPECT_NEAR(e.yaw_deg, h.yaw_deg, 1e-9);
}

TEST(NhpEvaluation, ThesisTables) {
  const auto tables = load_thesis_tables();
  ASSERT_EQ(tables[0].series.errors.size(), 10u);
  ASSERT_EQ(tables[1].series.errors.size(), 10u);
  // mpmath (30 digits) on the printed rows: mean, SD, one-sample t (df 9), two-sided p; per table, axis.
  const double ref[2][3][4] = {{{-0.05, 0.1881488772, -0.8403658068, 0.4224664243},
                                {-0.182, 0.3685044851, -1.561811477, 0.1527670834},
                                {0.005, 0.2940238086, 0.05377587746, 0.9582885012}},
                               {{-0.039, 0.1126893468, -1.094414266, 0.3021968008},
                                {-0.159, 0.6248101934, -0.804727825, 0.441715613},
                                {-0.038, 0.4549432199, -0.2641352719, 0.797624521}}};
  // Where the printed "Mean±SD" agrees with the printed rows within rounding (rows rounded to 0.01
  // move the mean by <= 0.005 and the SD by <= 0.005 sqrt(10/9) = 0.0053; the summary's own rounding
  // adds 0.005): Table 1 pitch mean, every Table 1 SD, Table 2 pitch and yaw SD. The others disagree
  // (see /tmp/nhp-stats-doc.md): Table 1 roll mean printed +0.05 (rows give -0.050), yaw -0.01
  // (+0.005); Table 2 means -0.06/-0.11/+0.02 (rows: -0.039/-0.159/-0.038), roll SD 0.10 (0.113).
  const bool consistent_mean[2][3] = {{false, true, false}, {false, false, false}};
  const bool consistent_sd[2][3] = {{true, true, true}, {false, true, true}};
  for (size_t t = 0; t < 2; ++t) {
    const auto s = summarize(tables[t].series);
    for (size_t a = 0; a < 3; ++a) {
      const auto& ax = s.axes[a];
      const double pm = axis_of(tables[t].printed_mean, a), psd = axis_of(tables[t].printed_sd, a);
      std::printf("Table %zu %-5s computed %+.4f ± %.4f (t %+.3f, p %.4f)   printed %+.2f ± %.2f\n", t + 1,
                  a == 0 ? "roll" : a == 1 ? "pitch" : "yaw", ax.mean_deg, ax.sd_deg, ax.vs_zero.t,
                  ax.vs_zero.p_two_sided, pm, psd);
      EXPECT_NEAR(ax.mean_deg, ref[t][a][0], 1e-12);
      EXPECT_NEAR(ax.sd_deg, ref[t][a][1], 1e-9);
      EXPECT_NEAR(ax.vs_zero.t, ref[t][a][2], 1e-8);
      EXPECT_NEAR(ax.vs_zero.p_two_sided, ref[t][a][3], 1e-9);
      EXPECT_DOUBLE_EQ(ax.vs_zero.df, 9);
      // The thesis's conclusion: no axis differs significantly from the virtual NHP (p > 0.05).
      EXPECT_GT(ax.vs_zero.p_two_sided, 0.05);
      EXPECT_EQ(std::fabs(ax.mean_deg - pm) <= 0.0100001, consistent_mean[t][a]) << t << " " << a;
      EXPECT_EQ(std::fabs(ax.sd_deg - psd) <= 0.0103, consistent_sd[t][a]) << t << " " << a;
    }
  }
  // Between the observers (independent, Student): mpmath t and p (df 18); not significant, as printed.
  const double ind[3][2] = {{-0.1586080271, 0.8757436477}, {-0.1002672935, 0.9212404688}, {0.2510274026, 0.8046361756}};
  const double welch[3][3] = {{-0.1586080271, 14.72087628, 0.8761331003},
                              {-0.1002672935, 14.58543443, 0.9214973525},
                              {0.2510274026, 15.40153443, 0.8051112193}};
  const auto e = evaluate_phantom({tables[0].series, tables[1].series},
                                  {{0, 1, Comparison::Student}, {0, 1, Comparison::Welch}});
  ASSERT_EQ(e.comparisons.size(), 2u);
  for (size_t a = 0; a < 3; ++a) {
    EXPECT_NEAR(e.comparisons[0].axes[a].t, ind[a][0], 1e-8);
    EXPECT_NEAR(e.comparisons[0].axes[a].p_two_sided, ind[a][1], 1e-9);
    EXPECT_DOUBLE_EQ(e.comparisons[0].axes[a].df, 18);
    EXPECT_NEAR(e.comparisons[1].axes[a].t, welch[a][0], 1e-8);
    EXPECT_NEAR(e.comparisons[1].axes[a].df, welch[a][1], 1e-7);
    EXPECT_NEAR(e.comparisons[1].axes[a].p_two_sided, welch[a][2], 1e-9);
  }
  const std::string table = format_evaluation_table(e);
  std::printf("%s", table.c_str());
  EXPECT_NE(table.find("observer 2 (Table 2)"), std::string::npos);
  EXPECT_NE(table.find("student"), std::string::npos);
  EXPECT_NE(table.find("-0.182 ± 0.369"), std::string::npos);
}

TEST(NhpEvaluation, JsonAndPairedComparison) {
  // Session 2 = session 1 shifted by differences {1, 2, 3} deg on roll only: paired t = 2 sqrt(3), df 2.
  ErrorSeries s1{"session 1", {{0.1, 0.2, 0.3}, {-0.4, 0.5, 0.0}, {0.7, -0.1, 0.2}}};
  ErrorSeries s2 = s1;
  s2.name = "session 2";
  const double yaw_shift[3] = {0.1, -0.1, 0.3};
  for (size_t i = 0; i < 3; ++i) {
    s2.errors[i].roll_deg -= static_cast<double>(i + 1);
    s2.errors[i].pitch_deg -= 0.5;  // the same shift on every photo: no spread, t infinite
    s2.errors[i].yaw_deg -= yaw_shift[i];
  }
  const auto e = evaluate_phantom({s1, s2}, {{0, 1, Comparison::Paired}});
  const auto j = nlohmann::json::parse(evaluation_json(e));
  EXPECT_DOUBLE_EQ(j["alpha"].get<double>(), 0.05);
  ASSERT_EQ(j["series"].size(), 2u);
  EXPECT_EQ(j["series"][1]["name"], "session 2");
  EXPECT_EQ(j["series"][0]["n"], 3);
  EXPECT_NEAR(j["series"][0]["roll"]["mean_deg"].get<double>(), 0.4 / 3, 1e-12);
  const auto& c = j["comparisons"][0];
  EXPECT_EQ(c["test"], "paired");
  EXPECT_NEAR(c["roll"]["t"].get<double>(), 2 * std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(c["roll"]["df"].get<double>(), 2, 0);
  EXPECT_NEAR(c["roll"]["mean_difference_deg"].get<double>(), 2, 1e-12);
  EXPECT_TRUE(c["pitch"]["t"].is_null());  // infinite t: JSON null
  EXPECT_EQ(c["pitch"]["p"].get<double>(), 0);
  EXPECT_NEAR(c["yaw"]["mean_difference_deg"].get<double>(), 0.1, 1e-12);
  // Identical series: t = 0/0 is an error, as are mismatched sizes and bad indices.
  EXPECT_THROW(compare(s1, s1, Comparison::Paired), og::ArgumentError);
  ErrorSeries short_series{"short", {s1.errors[0], s1.errors[1]}};
  EXPECT_THROW(compare(s1, short_series, Comparison::Paired), og::ArgumentError);
  EXPECT_NO_THROW(compare(s1, short_series, Comparison::Welch));
  EXPECT_THROW(evaluate_phantom({s1}, {{0, 1, Comparison::Student}}), og::ArgumentError);
  EXPECT_THROW(summarize(ErrorSeries{"one", {s1.errors[0]}}), og::ArgumentError);
}

TEST(NhpEvaluation, ErrorPlot) {
  og::test::TempFolder dir;
  const auto tables = load_thesis_tables();
  const std::string path = dir.file("errors.png");
  write_error_plot({tables[0].series, tables[1].series}, path);
  const og::Image img = og::read_png(path);
  ASSERT_EQ(img.width, kErrorPlotWidth_px);
  ASSERT_EQ(img.height, kErrorPlotHeight_px);
  // Each panel: non-white pixels in its plot area, and dots of both series' colours.
  for (int panel = 0; panel < 3; ++panel) {
    const auto rows = error_plot_panel_rows(panel);
    size_t ink = 0, blue = 0, red = 0;
    for (int y = rows[0]; y < rows[1]; ++y)
      for (int x = 120; x < img.width - 30; ++x) {
        const uint8_t* p = &img.rgba[(static_cast<size_t>(y) * static_cast<size_t>(img.width) + static_cast<size_t>(x)) * 4];
        if (p[0] < 250 || p[1] < 250 || p[2] < 250) ++ink;
        if (p[0] == 31 && p[1] == 119 && p[2] == 180) ++blue;
        if (p[0] == 214 && p[1] == 39 && p[2] == 40) ++red;
      }
    EXPECT_GT(ink, 2000u) << panel;
    EXPECT_GT(blue, 200u) << panel;  // 10 dots of ~90 px each (some under a line)
    EXPECT_GT(red, 200u) << panel;
    // The tick labels left of the axis are text: some dark pixels there.
    size_t text = 0;
    for (int y = rows[0] + 40; y < rows[1]; ++y)
      for (int x = 10; x < 100; ++x)
        if (img.rgba[(static_cast<size_t>(y) * static_cast<size_t>(img.width) + static_cast<size_t>(x)) * 4] < 128) ++text;
    EXPECT_GT(text, 50u) << panel;
  }
  EXPECT_THROW(write_error_plot({}, dir.file("none.png")), og::ArgumentError);
  EXPECT_THROW(write_error_plot({tables[0].series}, dir.file("missing/dir/x.png")), og::IoError);
  // A missing font: IoError naming the font file.
  const std::string no_font = dir.file("NoSuchFont.ttf");
  try {
    write_error_plot({tables[0].series}, dir.file("x.png"), no_font);
    ADD_FAILURE() << "no IoError";
  } catch (const og::IoError& e) {
    EXPECT_EQ(e.path(), no_font);
  }
  og::test::write_bytes(dir.file("bad.ttf"), "not a font");
  EXPECT_THROW(write_error_plot({tables[0].series}, dir.file("x.png"), dir.file("bad.ttf")), og::IoError);
}
