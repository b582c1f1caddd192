#include "nhp/evaluation.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <numbers>
#include <string>

#include "engine/frames.h"
#include "engine/error.h"

namespace og::nhp {
namespace {

constexpr std::array<const char*, 3> kAxisNames{"roll", "pitch", "yaw"};

const char* test_name(Comparison c) {
  switch (c) {
    case Comparison::Paired: return "paired";
    case Comparison::Student: return "student";
    case Comparison::Welch: return "welch";
  }
  return "?";
}

std::string fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

}  // namespace

RollPitchYaw roll_pitch_yaw_deg(const Eigen::Matrix3d& R) {
  if (!R.allFinite() || (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
      std::fabs(R.determinant() - 1.0) > 1e-6)
    throw ArgumentError("roll_pitch_yaw_deg: the matrix is not a rotation");
  return decompose_head_angles(R);
}

Eigen::Matrix3d rotation_from_roll_pitch_yaw(const RollPitchYaw& a) { return compose_head_angles(a); }

PhantomFrame phantom_frame(const std::array<Eigen::Vector3d, 4>& m) {
  for (size_t i = 0; i < m.size(); ++i)
    if (!m[i].allFinite())
      throw ArgumentError(std::string("phantom_frame: marker m").append(std::to_string(i)).append(" is not finite"));
  const Eigen::Vector3d e1 = m[1] - m[0];
  const Eigen::Vector3d e2 = m[2] - m[0];
  const double size = std::max({e1.norm(), e2.norm(), (m[3] - m[0]).norm()});
  if (!(e1.norm() > 1e-9 * size) || size == 0) throw ArgumentError("phantom_frame: markers m0 and m1 coincide");
  const Eigen::Vector3d x = e1.normalized();
  const Eigen::Vector3d y_raw = e2 - x * x.dot(e2);
  if (!(y_raw.norm() > 1e-9 * size)) throw ArgumentError("phantom_frame: marker m2 lies on the line m0-m1");
  const Eigen::Vector3d y = y_raw.normalized();
  const Eigen::Vector3d z = x.cross(y);
  PhantomFrame f;
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  f.T_ct_phantom.linear() = R;
  f.T_ct_phantom.translation() = m[0];
  f.m3_off_plane_mm = z.dot(m[3] - m[0]);
  return f;
}

RollPitchYaw phantom_error_deg(const Eigen::Matrix3d& R_nhp_ct, const PhantomFrame& phantom) {
  return roll_pitch_yaw_deg(R_nhp_ct * phantom.T_ct_phantom.linear());
}

std::vector<double> axis_values(const ErrorSeries& series, int axis) {
  if (axis < 0 || axis > 2) throw ArgumentError("axis_values: axis must be 0 (roll), 1 (pitch) or 2 (yaw)");
  std::vector<double> v;
  v.reserve(series.errors.size());
  for (const auto& e : series.errors) v.push_back(axis == 0 ? e.roll_deg : axis == 1 ? e.pitch_deg : e.yaw_deg);
  return v;
}

SeriesSummary summarize(const ErrorSeries& series) {
  if (series.errors.size() < 2)
    throw ArgumentError(std::string("summarize: series '").append(series.name).append("' needs at least 2 photos"));
  SeriesSummary s;
  s.name = series.name;
  s.n = series.errors.size();
  for (int a = 0; a < 3; ++a) {
    const auto v = axis_values(series, a);
    auto& ax = s.axes[static_cast<size_t>(a)];
    ax.mean_deg = stats::mean(v);
    ax.sd_deg = stats::standard_deviation(v);
    ax.vs_zero = stats::one_sample_t_test(v, 0.0);
  }
  return s;
}

SeriesComparison compare(const ErrorSeries& a, const ErrorSeries& b, Comparison test) {
  SeriesComparison c;
  c.a = a.name;
  c.b = b.name;
  c.test = test;
  for (int i = 0; i < 3; ++i) {
    const auto va = axis_values(a, i), vb = axis_values(b, i);
    auto& r = c.axes[static_cast<size_t>(i)];
    switch (test) {
      case Comparison::Paired: r = stats::paired_t_test(va, vb); break;
      case Comparison::Student: r = stats::student_t_test(va, vb); break;
      case Comparison::Welch: r = stats::welch_t_test(va, vb); break;
    }
  }
  return c;
}

PhantomEvaluation evaluate_phantom(const std::vector<ErrorSeries>& series,
                                   const std::vector<ComparisonRequest>& comparisons, double alpha) {
  if (!(alpha > 0 && alpha < 1)) throw ArgumentError("evaluate_phantom: alpha must be in (0, 1)");
  PhantomEvaluation e;
  e.alpha = alpha;
  for (const auto& s : series) e.series.push_back(summarize(s));
  for (const auto& r : comparisons) {
    if (r.a >= series.size() || r.b >= series.size())
      throw ArgumentError(std::string("evaluate_phantom: comparison index out of range (")
                              .append(std::to_string(series.size()))
                              .append(" series)"));
    e.comparisons.push_back(compare(series[r.a], series[r.b], r.test));
  }
  return e;
}

std::string format_evaluation_table(const PhantomEvaluation& e) {
  const auto mark = [&](double p) { return std::string(p < e.alpha ? " *" : "  "); };
  std::string out;
  out.append("Series (one-sample t-test vs 0)      n  axis    mean±SD (deg)        t      df       p\n");
  for (const auto& s : e.series) {
    for (size_t a = 0; a < 3; ++a) {
      const auto& ax = s.axes[a];
      char line[256];
      std::snprintf(line, sizeof line, "%-34.34s %3zu  %-5s %7.3f ± %-6.3f  %8.3f %7.2f %7.4f%s\n",
                    a == 0 ? s.name.c_str() : "", s.n, kAxisNames[a], ax.mean_deg, ax.sd_deg, ax.vs_zero.t,
                    ax.vs_zero.df, ax.vs_zero.p_two_sided, mark(ax.vs_zero.p_two_sided).c_str());
      out.append(line);
    }
  }
  if (!e.comparisons.empty()) {
    out.append("\nComparison                                 test     axis   diff (deg)        t      df       p\n");
    for (const auto& c : e.comparisons) {
      const std::string name = std::string(c.a).append(" vs ").append(c.b);
      for (size_t a = 0; a < 3; ++a) {
        const auto& r = c.axes[a];
        char line[320];
        std::snprintf(line, sizeof line, "%-42.42s %-8s %-5s %10.3f  %8.3f %7.2f %7.4f%s\n",
                      a == 0 ? name.c_str() : "", a == 0 ? test_name(c.test) : "", kAxisNames[a],
                      r.mean_difference, r.t, r.df, r.p_two_sided, mark(r.p_two_sided).c_str());
        out.append(line);
      }
    }
  }
  out.append(fmt("(* p < %.3g)\n", e.alpha));
  return out;
}

std::string evaluation_json(const PhantomEvaluation& e) {
  using nlohmann::json;
  // Infinite t (no spread) is written as null: JSON has no infinity.
  const auto num = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
  json j;
  j["alpha"] = e.alpha;
  j["series"] = json::array();
  for (const auto& s : e.series) {
    json js{{"name", s.name}, {"n", s.n}};
    for (size_t a = 0; a < 3; ++a) {
      const auto& ax = s.axes[a];
      js[kAxisNames[a]] = {{"mean_deg", ax.mean_deg}, {"sd_deg", ax.sd_deg}, {"t", num(ax.vs_zero.t)},
                           {"df", ax.vs_zero.df}, {"p", ax.vs_zero.p_two_sided}};
    }
    j["series"].push_back(js);
  }
  j["comparisons"] = json::array();
  for (const auto& c : e.comparisons) {
    json jc{{"a", c.a}, {"b", c.b}, {"test", test_name(c.test)}};
    for (size_t a = 0; a < 3; ++a) {
      const auto& r = c.axes[a];
      jc[kAxisNames[a]] = {{"t", num(r.t)}, {"df", r.df}, {"p", r.p_two_sided}, {"mean_difference_deg", r.mean_difference}};
    }
    j["comparisons"].push_back(jc);
  }
  return j.dump(2);
}

}  // namespace og::nhp
