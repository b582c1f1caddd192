// One-way ANOVA and the F distribution: NIST StRD "SiRstv" (certified values), closed forms of the
// F tail, and the identities F(1, d) = t(d)^2 and two-group ANOVA F = Student t^2.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "engine/error.h"
#include "engine/stats.h"

using namespace og::stats;

// NIST Statistical Reference Datasets, ANOVA, "SiRstv" (silicon resistivity, 5 instruments x 5
// runs, lower difficulty), https://www.itl.nist.gov/div898/strd/anova/SiRstv.html. Certified:
// between df 4, SS 5.11462616000000E-02, MS 1.27865654000000E-02, F 1.18046237440255E+00;
// within df 20, SS 2.16636560000000E-01, MS 1.08318280000000E-02; R^2 1.90999039051129E-01.
TEST(StatsAnova, NistSiRstvCertifiedValues) {
  const std::vector<std::vector<double>> groups{
      {196.3052, 196.1240, 196.1890, 196.2569, 196.3403}, {196.3042, 196.3825, 196.1669, 196.3257, 196.0422},
      {196.1303, 196.2005, 196.2889, 196.0343, 196.1811}, {196.2795, 196.1748, 196.1494, 196.1485, 195.9885},
      {196.2119, 196.1051, 196.1850, 196.0052, 196.2090}};
  const Anova a = one_way_anova(groups);
  EXPECT_EQ(a.df_between, 4);
  EXPECT_EQ(a.df_within, 20);
  EXPECT_NEAR(a.ss_between, 5.11462616000000E-02, 1e-9);
  EXPECT_NEAR(a.ms_between, 1.27865654000000E-02, 1e-9);
  EXPECT_NEAR(a.ss_within, 2.16636560000000E-01, 1e-9);
  EXPECT_NEAR(a.ms_within, 1.08318280000000E-02, 1e-9);
  EXPECT_NEAR(a.f, 1.18046237440255, 1e-7);  // data near 196: cancellation limits the digits
  EXPECT_NEAR(a.ss_between / (a.ss_between + a.ss_within), 1.90999039051129E-01, 1e-8);
  // p: closed form for df1 = 4 (even): P(F >= f) = sum_{j<2} C(m/2+j-1, j) x^{m/2} (1-x)^j with
  // x = d2/(d2 + d1 f), m = d2 = 20: x^10 (1 + 10 (1 - x)). R's pf(1.1805, 4, 20, lower=F) = 0.349.
  const double x = 20.0 / (20.0 + 4.0 * a.f);
  EXPECT_NEAR(a.p, std::pow(x, 10) * (1 + 10 * (1 - x)), 1e-12);
  EXPECT_NEAR(a.p, 0.349, 5e-4);
}

TEST(StatsAnova, FTailClosedForms) {
  for (double f : {0.0, 0.1, 0.5, 1.0, 2.5, 7.0, 40.0}) {
    // df1 = 2: P(F >= f) = (1 + 2 f / d2)^(-d2/2).
    for (double d2 : {1.0, 3.0, 10.0, 57.5})
      EXPECT_NEAR(f_distribution_upper_p(f, 2, d2), std::pow(1 + 2 * f / d2, -d2 / 2), 1e-12) << f << " " << d2;
    // df1 = d2 = 2: 1 / (1 + f).
    EXPECT_NEAR(f_distribution_upper_p(f, 2, 2), 1 / (1 + f), 1e-13);
    // F(1, d) = T(d)^2: P(F >= t^2) = two-sided t p.
    for (double d : {1.0, 4.0, 19.0})
      EXPECT_NEAR(f_distribution_upper_p(f, 1, d), student_t_two_sided_p(std::sqrt(f), d), 1e-12);
  }
  EXPECT_EQ(f_distribution_upper_p(INFINITY, 3, 4), 0);
  EXPECT_THROW(f_distribution_upper_p(-1, 3, 4), og::ArgumentError);
  EXPECT_THROW(f_distribution_upper_p(1, 0, 4), og::ArgumentError);
}

TEST(StatsAnova, TwoGroupsEqualStudentTSquared) {
  // Student's sleep data (Cushny & Peebles, as in R's `sleep`), groups 1 and 2.
  const std::vector<double> a{0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0};
  const std::vector<double> b{1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4};
  const Anova an = one_way_anova({a, b});
  const TTest t = student_t_test(a, b);
  EXPECT_NEAR(an.f, t.t * t.t, 1e-12);
  EXPECT_NEAR(an.p, t.p_two_sided, 1e-12);
  // R: t.test(extra ~ group, data = sleep, var.equal = TRUE): t = -1.8608, df = 18, p = 0.07919.
  EXPECT_NEAR(an.p, 0.07919, 5e-6);
}

TEST(StatsAnova, HandWorkedExampleAndErrors) {
  // Groups {1,2,3}, {4,5,6}, {7,8,9}: means 2, 5, 8, grand 5; SSB = 3 (9 + 0 + 9) = 54, SSW = 6;
  // F = (54/2) / (6/6) = 27, p = (1 + 2*27/6)^(-3) = 10^-3.
  const Anova a = one_way_anova({{1, 2, 3}, {4, 5, 6}, {7, 8, 9}});
  EXPECT_NEAR(a.ss_between, 54, 1e-12);
  EXPECT_NEAR(a.ss_within, 6, 1e-12);
  EXPECT_NEAR(a.f, 27, 1e-12);
  EXPECT_NEAR(a.p, 1e-3, 1e-14);
  EXPECT_THROW(one_way_anova({{1, 2, 3}}), og::ArgumentError);
  EXPECT_THROW(one_way_anova({{1, 2}, {}}), og::ArgumentError);
  EXPECT_THROW(one_way_anova({{1}, {2}}), og::ArgumentError);
  EXPECT_THROW(one_way_anova({{1, 1}, {1, 1}}), og::ArgumentError);
  const Anova inf = one_way_anova({{1, 1}, {2, 2}});
  EXPECT_TRUE(std::isinf(inf.f));
  EXPECT_EQ(inf.p, 0);
}
