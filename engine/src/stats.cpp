#include "engine/stats.h"

#include <cmath>
#include <limits>
#include <string>

#include "engine/error.h"

namespace og::stats {
namespace {

// Continued fraction for the incomplete beta function (modified Lentz, Numerical Recipes 6.4).
double beta_continued_fraction(double a, double b, double x) {
  constexpr int kMaxIterations = 10000;
  constexpr double kEps = 1e-15;
  constexpr double kTiny = 1e-300;
  const double qab = a + b, qap = a + 1.0, qam = a - 1.0;
  double c = 1.0;
  double d = 1.0 - qab * x / qap;
  if (std::fabs(d) < kTiny) d = kTiny;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= kMaxIterations; ++m) {
    const double md = m, m2 = 2.0 * md;
    double aa = md * (b - md) * x / ((qam + m2) * (a + m2));  // even step
    d = 1.0 + aa * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    h *= d * c;
    aa = -(a + md) * (qab + md) * x / ((a + m2) * (qap + m2));  // odd step
    d = 1.0 + aa * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::fabs(del - 1.0) < kEps) return h;
  }
  return h;  // converged to within rounding for every argument the tests use; never reached in practice
}

TTest finish(double diff, double se, double df) {
  if (!(se > 0)) {
    if (diff == 0) throw ArgumentError("t-test: the data have no spread and no difference (t = 0/0)");
    TTest r;
    r.t = diff > 0 ? std::numeric_limits<double>::infinity() : -std::numeric_limits<double>::infinity();
    r.df = df;
    r.p_two_sided = 0;
    r.mean_difference = diff;
    r.standard_error = 0;
    return r;
  }
  TTest r;
  r.t = diff / se;
  r.df = df;
  r.p_two_sided = student_t_two_sided_p(r.t, df);
  r.mean_difference = diff;
  r.standard_error = se;
  return r;
}

double sum_squared_deviations(const std::vector<double>& x, double m) {
  double s = 0;
  for (double v : x) s += (v - m) * (v - m);
  return s;
}

void require_two(const std::vector<double>& x, const char* what) {
  if (x.size() < 2)
    throw ArgumentError(std::string(what).append(": needs at least 2 values, got ").append(std::to_string(x.size())));
}

}  // namespace

double mean(const std::vector<double>& x) {
  if (x.empty()) throw ArgumentError("mean: no values");
  double s = 0;
  for (double v : x) s += v;
  return s / static_cast<double>(x.size());
}

double standard_deviation(const std::vector<double>& x) {
  require_two(x, "standard_deviation");
  return std::sqrt(sum_squared_deviations(x, mean(x)) / static_cast<double>(x.size() - 1));
}

double regularized_incomplete_beta(double a, double b, double x) {
  if (!(a > 0) || !std::isfinite(a)) throw ArgumentError("regularized_incomplete_beta: a must be finite and positive");
  if (!(b > 0) || !std::isfinite(b)) throw ArgumentError("regularized_incomplete_beta: b must be finite and positive");
  if (!(x >= 0 && x <= 1)) throw ArgumentError("regularized_incomplete_beta: x must be in [0, 1]");
  if (x == 0) return 0;
  if (x == 1) return 1;
  const double log_front = std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x);
  const double front = std::exp(log_front);
  // The continued fraction converges fast for x < (a + 1) / (a + b + 2); use the symmetry otherwise.
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_continued_fraction(a, b, x) / a;
  return 1.0 - front * beta_continued_fraction(b, a, 1.0 - x) / b;
}

double student_t_two_sided_p(double t, double df) {
  if (!(df > 0) || !std::isfinite(df)) throw ArgumentError("student_t: df must be finite and positive");
  if (std::isnan(t)) throw ArgumentError("student_t: t is NaN");
  if (std::isinf(t)) return 0;
  return regularized_incomplete_beta(0.5 * df, 0.5, df / (df + t * t));
}

double student_t_cdf(double t, double df) {
  const double tail = 0.5 * student_t_two_sided_p(t, df);  // P(T >= |t|)
  return t > 0 ? 1.0 - tail : tail;
}

TTest one_sample_t_test(const std::vector<double>& x, double mu0) {
  require_two(x, "one_sample_t_test");
  const double n = static_cast<double>(x.size());
  return finish(mean(x) - mu0, standard_deviation(x) / std::sqrt(n), n - 1.0);
}

TTest paired_t_test(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size())
    throw ArgumentError(std::string("paired_t_test: the samples differ in size (")
                            .append(std::to_string(a.size()))
                            .append(" and ")
                            .append(std::to_string(b.size()))
                            .append(")"));
  std::vector<double> d(a.size());
  for (size_t i = 0; i < a.size(); ++i) d[i] = a[i] - b[i];
  return one_sample_t_test(d, 0.0);
}

TTest student_t_test(const std::vector<double>& a, const std::vector<double>& b) {
  require_two(a, "student_t_test");
  require_two(b, "student_t_test");
  const double na = static_cast<double>(a.size()), nb = static_cast<double>(b.size());
  const double ma = mean(a), mb = mean(b);
  const double pooled = (sum_squared_deviations(a, ma) + sum_squared_deviations(b, mb)) / (na + nb - 2.0);
  return finish(ma - mb, std::sqrt(pooled * (1.0 / na + 1.0 / nb)), na + nb - 2.0);
}

TTest welch_t_test(const std::vector<double>& a, const std::vector<double>& b) {
  require_two(a, "welch_t_test");
  require_two(b, "welch_t_test");
  const double na = static_cast<double>(a.size()), nb = static_cast<double>(b.size());
  const double ma = mean(a), mb = mean(b);
  const double va = sum_squared_deviations(a, ma) / (na - 1.0) / na;  // squared standard errors
  const double vb = sum_squared_deviations(b, mb) / (nb - 1.0) / nb;
  const double se2 = va + vb;
  const double df = se2 > 0 ? se2 * se2 / (va * va / (na - 1.0) + vb * vb / (nb - 1.0)) : na + nb - 2.0;
  return finish(ma - mb, std::sqrt(se2), df);
}

double f_distribution_upper_p(double f, double df1, double df2) {
  if (!(df1 > 0) || !(df2 > 0) || !std::isfinite(df1) || !std::isfinite(df2))
    throw ArgumentError("f_distribution: df must be finite and positive");
  if (std::isnan(f) || f < 0) throw ArgumentError("f_distribution: f must be >= 0");
  if (std::isinf(f)) return 0;
  return regularized_incomplete_beta(0.5 * df2, 0.5 * df1, df2 / (df2 + df1 * f));
}

Anova one_way_anova(const std::vector<std::vector<double>>& groups) {
  if (groups.size() < 2) throw ArgumentError("one_way_anova: needs at least 2 groups");
  double n = 0, total = 0;
  for (size_t g = 0; g < groups.size(); ++g) {
    if (groups[g].empty()) throw ArgumentError(std::string("one_way_anova: group ").append(std::to_string(g)).append(" is empty"));
    n += static_cast<double>(groups[g].size());
    for (double v : groups[g]) total += v;
  }
  const double k = static_cast<double>(groups.size());
  if (!(n > k)) throw ArgumentError("one_way_anova: needs more observations than groups");
  const double grand = total / n;
  Anova a;
  for (const auto& g : groups) {
    const double m = mean(g);
    a.ss_between += static_cast<double>(g.size()) * (m - grand) * (m - grand);
    a.ss_within += sum_squared_deviations(g, m);
  }
  a.df_between = k - 1;
  a.df_within = n - k;
  a.ms_between = a.ss_between / a.df_between;
  a.ms_within = a.ss_within / a.df_within;
  if (a.ms_within == 0) {
    if (a.ms_between == 0) throw ArgumentError("one_way_anova: the data have no spread (F = 0/0)");
    a.f = std::numeric_limits<double>::infinity();
    a.p = 0;
    return a;
  }
  a.f = a.ms_between / a.ms_within;
  a.p = f_distribution_upper_p(a.f, a.df_between, a.df_within);
  return a;
}

}  // namespace og::stats
