#pragma once
// Descriptive statistics, Student t-tests and one-way ANOVA (thesis §2.6: one-sample t-test
// against 0, paired t-test between sessions, independent t-test between observers; §3.9: t-test
// between methods, one-way ANOVA across surgeries).
// The t distribution is computed from the regularised incomplete beta function (continued
// fraction, Numerical Recipes' betacf), no external library.
#include <vector>

namespace og::stats {

/// Arithmetic mean. Throws og::ArgumentError when `x` is empty.
double mean(const std::vector<double>& x);
/// Sample standard deviation (divisor n - 1). Throws og::ArgumentError when x has fewer than 2 values.
double standard_deviation(const std::vector<double>& x);

/// Regularised incomplete beta I_x(a, b), a, b > 0, 0 <= x <= 1. Throws og::ArgumentError otherwise.
double regularized_incomplete_beta(double a, double b, double x);
/// Cumulative distribution P(T <= t) of Student's t with `df` > 0 degrees of freedom (df need not
/// be an integer; t may be +-infinity). Throws og::ArgumentError when df is not finite and positive.
double student_t_cdf(double t, double df);
/// Two-sided tail probability P(|T| >= |t|) for Student's t with `df` degrees of freedom.
double student_t_two_sided_p(double t, double df);

/// The result of a t-test.
struct TTest {
  double t = 0;                ///< the t statistic (+-infinity when the data have no spread)
  double df = 0;               ///< degrees of freedom (fractional for Welch)
  double p_two_sided = 1;      ///< P(|T| >= |t|) under the null hypothesis
  double mean_difference = 0;  ///< mean(x) - mu0, mean(a - b), or mean(a) - mean(b)
  double standard_error = 0;   ///< the denominator of t
};

/// One-sample t-test of mean(x) against mu0 (df = n - 1). Needs n >= 2; throws og::ArgumentError
/// when n < 2 or when the data have no spread and mean(x) == mu0 (t = 0/0).
TTest one_sample_t_test(const std::vector<double>& x, double mu0);
/// Paired t-test of mean(a - b) against 0 (df = n - 1). Throws og::ArgumentError when the sizes differ
/// (or as one_sample_t_test on the differences).
TTest paired_t_test(const std::vector<double>& a, const std::vector<double>& b);
/// Independent two-sample Student t-test with pooled variance (df = na + nb - 2).
TTest student_t_test(const std::vector<double>& a, const std::vector<double>& b);
/// Independent two-sample Welch t-test (unequal variances; Welch-Satterthwaite df).
TTest welch_t_test(const std::vector<double>& a, const std::vector<double>& b);

/// Upper tail P(F >= f) of the F distribution with (df1, df2) > 0 degrees of freedom, through
/// I_{df2/(df2+df1 f)}(df2/2, df1/2). Throws og::ArgumentError for non-positive df or NaN / negative f.
double f_distribution_upper_p(double f, double df1, double df2);

/// The result of a one-way analysis of variance.
struct Anova {
  double ss_between = 0;  ///< sum over groups of n_g (mean_g - grand mean)^2
  double ss_within = 0;   ///< sum over groups of sum (x - mean_g)^2
  double df_between = 0;  ///< groups - 1
  double df_within = 0;   ///< observations - groups
  double ms_between = 0;  ///< ss_between / df_between
  double ms_within = 0;   ///< ss_within / df_within
  double f = 0;           ///< ms_between / ms_within (+infinity when the groups have no spread but differ)
  double p = 1;           ///< P(F >= f) under the null hypothesis of equal means
};

/// One-way ANOVA of `groups` (each a sample). Throws og::ArgumentError for fewer than 2 groups, an
/// empty group, no within-group degrees of freedom, or no spread at all (F = 0/0).
Anova one_way_anova(const std::vector<std::vector<double>>& groups);

}  // namespace og::stats
