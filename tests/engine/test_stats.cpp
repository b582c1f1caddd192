// Statistics: the t distribution against mpmath (betainc, 30 digits), printed tables and closed forms;
// the t-tests against textbook examples (Student's sleep data, R's printed results) and closed forms.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "engine/error.h"
#include "engine/stats.h"

using namespace og::stats;

TEST(Stats, MeanAndSampleSd) {
  EXPECT_DOUBLE_EQ(mean({1, 2, 3, 4}), 2.5);
  // SD with n - 1 of {2, 4, 4, 4, 5, 5, 7, 9}: sum of squares 32, / 7.
  EXPECT_NEAR(standard_deviation({2, 4, 4, 4, 5, 5, 7, 9}), std::sqrt(32.0 / 7.0), 1e-14);
  EXPECT_THROW(mean({}), og::ArgumentError);
  EXPECT_THROW(standard_deviation({1.0}), og::ArgumentError);
}

TEST(Stats, IncompleteBetaClosedForms) {
  for (double x : {0.0, 0.01, 0.3, 0.5, 0.77, 0.999, 1.0}) {
    EXPECT_NEAR(regularized_incomplete_beta(1, 1, x), x, 1e-13) << x;
    EXPECT_NEAR(regularized_incomplete_beta(3.5, 1, x), std::pow(x, 3.5), 1e-13) << x;
    EXPECT_NEAR(regularized_incomplete_beta(1, 4.25, x), 1 - std::pow(1 - x, 4.25), 1e-13) << x;
    EXPECT_NEAR(regularized_incomplete_beta(0.5, 0.5, x), 2 / std::numbers::pi * std::asin(std::sqrt(x)), 1e-13) << x;
    // I_x(2, 2) = 3x^2 - 2x^3.
    EXPECT_NEAR(regularized_incomplete_beta(2, 2, x), 3 * x * x - 2 * x * x * x, 1e-13) << x;
  }
  EXPECT_THROW(regularized_incomplete_beta(0, 1, 0.5), og::ArgumentError);
  EXPECT_THROW(regularized_incomplete_beta(1, 1, 1.5), og::ArgumentError);
}

TEST(Stats, StudentTCdfKnownValues) {
  // Printed values: t = 2.0, df = 10: two-sided 0.07339; t(0.95, 10) = 1.812 (table).
  EXPECT_NEAR(student_t_two_sided_p(2.0, 10), 0.07339, 5e-6);
  EXPECT_NEAR(1 - student_t_cdf(1.812, 10), 0.05, 1e-4);
  // mpmath.betainc(df/2, 1/2, 0, df/(df+t^2), regularized=True), 30 digits.
  EXPECT_NEAR(student_t_two_sided_p(2.0, 10), 0.0733880347707403751, 1e-13);
  EXPECT_NEAR(1 - student_t_cdf(1.812, 10), 0.0500376310329236433, 1e-13);
  EXPECT_NEAR(student_t_cdf(0.5, 3.7), 0.677332183340034019, 1e-13);
  EXPECT_NEAR(student_t_cdf(-1.3, 17.776), 0.105102972417699312, 1e-13);
  EXPECT_NEAR(student_t_cdf(0.1, 100), 0.539727734452077670, 1e-13);
  EXPECT_NEAR(student_t_cdf(8, 5), 0.999753546669713778, 1e-13);
  EXPECT_NEAR(student_t_cdf(2.5, 0.7), 0.840147818659363105, 1e-13);
}

TEST(Stats, StudentTCdfClosedForms) {
  for (double t : {-30.0, -3.0, -1.0, -0.2, 0.0, 0.4, 1.5, 6.0, 100.0}) {
    // df = 1: Cauchy. df = 2: 1/2 + t / (2 sqrt(2 + t^2)).
    // df = 3: 1/2 + (atan(u) + u / (1 + u^2)) / pi, u = t / sqrt(3).
    EXPECT_NEAR(student_t_cdf(t, 1), 0.5 + std::atan(t) / std::numbers::pi, 1e-13) << t;
    EXPECT_NEAR(student_t_cdf(t, 2), 0.5 + t / (2 * std::sqrt(2 + t * t)), 1e-13) << t;
    const double u = t / std::sqrt(3.0);
    EXPECT_NEAR(student_t_cdf(t, 3), 0.5 + (std::atan(u) + u / (1 + u * u)) / std::numbers::pi, 1e-13) << t;
    // Symmetry.
    EXPECT_NEAR(student_t_cdf(t, 7.3) + student_t_cdf(-t, 7.3), 1.0, 1e-14) << t;
  }
  // Large df: the normal distribution, Phi(1.96) = 0.9750021.
  EXPECT_NEAR(student_t_cdf(1.96, 1e7), 0.5 * std::erfc(-1.96 / std::sqrt(2.0)), 1e-7);
  EXPECT_DOUBLE_EQ(student_t_cdf(std::numeric_limits<double>::infinity(), 4), 1.0);
  EXPECT_DOUBLE_EQ(student_t_cdf(-std::numeric_limits<double>::infinity(), 4), 0.0);
  EXPECT_THROW(student_t_cdf(1.0, 0.0), og::ArgumentError);
  EXPECT_THROW(student_t_cdf(1.0, std::nan("")), og::ArgumentError);
}

TEST(Stats, StudentTCdfAgainstNumericalIntegration) {
  // Brute force: Simpson's rule on the density from 0 to t (CDF = 1/2 + integral).
  for (double df : {1.5, 4.0, 9.0, 23.0})
    for (double t : {0.3, 1.0, 2.2, 4.0}) {
      const double c = std::exp(std::lgamma((df + 1) / 2) - std::lgamma(df / 2)) / std::sqrt(df * std::numbers::pi);
      const auto pdf = [&](double x) { return c * std::pow(1 + x * x / df, -(df + 1) / 2); };
      const int n = 20000;
      const double h = t / n;
      double s = pdf(0) + pdf(t);
      for (int i = 1; i < n; ++i) s += (i % 2 ? 4 : 2) * pdf(i * h);
      EXPECT_NEAR(student_t_cdf(t, df), 0.5 + s * h / 3, 1e-12) << "t " << t << " df " << df;
    }
}

namespace {
// Student's sleep data (Cushny & Peebles 1905; R's `sleep`): extra hours of sleep, drug 1 and 2, same 10 patients.
const std::vector<double> kSleep1{0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0};
const std::vector<double> kSleep2{1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4};
}  // namespace

TEST(Stats, PairedTTestSleepData) {
  // R: t.test(extra ~ group, data = sleep, paired = TRUE) reports t = -4.0621, df = 9, p-value = 0.002833.
  const auto r = paired_t_test(kSleep1, kSleep2);
  EXPECT_NEAR(r.t, -4.0621, 5e-5);
  EXPECT_DOUBLE_EQ(r.df, 9);
  EXPECT_NEAR(r.p_two_sided, 0.002833, 5e-7);
  EXPECT_NEAR(r.mean_difference, -1.58, 1e-12);
  // mpmath: t = 4.06212768338203611, p = 0.00283289019738427274.
  EXPECT_NEAR(-r.t, 4.06212768338203611, 1e-12);
  EXPECT_NEAR(r.p_two_sided, 0.00283289019738427274, 1e-14);
  EXPECT_THROW(paired_t_test(kSleep1, {1.0, 2.0}), og::ArgumentError);
}

TEST(Stats, IndependentTTestsSleepData) {
  // R: t.test(extra ~ group, data = sleep, var.equal = TRUE): t = -1.8608, df = 18, p-value = 0.07919;
  //    t.test(extra ~ group, data = sleep) (Welch): t = -1.8608, df = 17.776, p-value = 0.07939.
  const auto s = student_t_test(kSleep1, kSleep2);
  EXPECT_NEAR(s.t, -1.8608, 5e-5);
  EXPECT_DOUBLE_EQ(s.df, 18);
  EXPECT_NEAR(s.p_two_sided, 0.07919, 5e-6);
  const auto w = welch_t_test(kSleep1, kSleep2);
  EXPECT_NEAR(w.t, -1.8608, 5e-5);
  EXPECT_NEAR(w.df, 17.776, 5e-4);
  EXPECT_NEAR(w.p_two_sided, 0.07939, 5e-6);
}

TEST(Stats, OneSampleClosedForms) {
  // {1, 2, 3} vs 0: mean 2, SD 1, t = 2 sqrt(3), df 2, two-sided p = 1 - t / sqrt(2 + t^2).
  const auto r = one_sample_t_test({1, 2, 3}, 0);
  const double t = 2 * std::sqrt(3.0);
  EXPECT_NEAR(r.t, t, 1e-13);
  EXPECT_DOUBLE_EQ(r.df, 2);
  EXPECT_NEAR(r.p_two_sided, 1 - t / std::sqrt(2 + t * t), 1e-13);
  // Against its own mean: t = 0, p = 1.
  const auto z = one_sample_t_test({1, 2, 3}, 2);
  EXPECT_NEAR(z.t, 0, 1e-15);
  EXPECT_NEAR(z.p_two_sided, 1, 1e-15);
  // No spread: infinite t, p = 0; no spread and no difference: an error.
  const auto inf = one_sample_t_test({0.5, 0.5, 0.5}, 0);
  EXPECT_TRUE(std::isinf(inf.t));
  EXPECT_EQ(inf.p_two_sided, 0);
  EXPECT_THROW(one_sample_t_test({0.5, 0.5}, 0.5), og::ArgumentError);
  EXPECT_THROW(one_sample_t_test({0.5}, 0), og::ArgumentError);
}

TEST(Stats, WelchEqualsStudentForEqualSizesAndSpreads) {
  // Equal n: the Welch statistic equals the pooled one; equal variances too: df = 2n - 2.
  const std::vector<double> a{1, 2, 3, 4}, b{3, 4, 5, 6};
  const auto s = student_t_test(a, b), w = welch_t_test(a, b);
  EXPECT_NEAR(w.t, s.t, 1e-13);
  EXPECT_NEAR(w.df, 6, 1e-12);
  EXPECT_NEAR(w.p_two_sided, s.p_two_sided, 1e-13);
  // Closed form: diff -2, pooled variance 5/3, se = sqrt(5/3 * 1/2), t = -2 / se.
  EXPECT_NEAR(s.t, -2 / std::sqrt(5.0 / 6.0), 1e-13);
}
