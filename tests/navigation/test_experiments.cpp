// The simulated accuracy experiments: zero noise gives zero error; tracker noise alone matches the
// first-order prediction built from predicted_tre_mm; the summaries equal engine stats recomputed
// on the raw readings; determinism per seed.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "engine/error.h"
#include "engine/stats.h"
#include "navigation/experiments.h"

using namespace og::nav;

TEST(Experiments, ZeroNoiseGivesZeroError) {
  ExperimentOptions o;
  o.noise = NoiseModel::none();
  const SimpleExperiment s = run_simple_condition(o);
  ASSERT_EQ(s.surgeries.size(), 12u);
  ASSERT_EQ(s.readings.size(), 12u * 6u * 5u);
  for (const auto& r : s.readings) {
    EXPECT_LT(r.system_mm.norm(), 1e-9);
    EXPECT_LT(r.conventional_mm.norm(), 1e-9);
  }
  const ClinicalExperiment c = run_clinical_condition(o);
  ASSERT_EQ(c.readings.size(), 7u * 8u * 5u);
  for (const auto& r : c.readings) EXPECT_LT(r.system_mm.norm(), 1e-9);
}

TEST(Experiments, MovesAreTheThesisTwelve) {
  const auto m = simple_condition_moves(3, 3);
  ASSERT_EQ(m.size(), 12u);
  EXPECT_EQ(m[0].first, "X direction (+3mm)");
  EXPECT_NEAR(m[0].second.translation().x(), 3, 1e-12);
  EXPECT_NEAR(m[5].second.translation().z(), -3, 1e-12);
  for (int i = 6; i < 12; ++i)
    EXPECT_NEAR(Eigen::AngleAxisd(m[static_cast<size_t>(i)].second.linear()).angle() * 180 / M_PI, 3, 1e-9) << i;
}

TEST(Experiments, TrackerNoiseOnlyMatchesPrediction) {
  ExperimentOptions o;
  o.noise = NoiseModel::none();
  o.noise.tracker_marker_rms_mm = 0.25;
  o.measurements = 40;
  double sq = 0, pred_sq = 0;
  int n = 0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    o.seed = seed;
    const SimpleExperiment s = run_simple_condition(o);
    for (const auto& r : s.readings) {
      sq += r.system_mm.squaredNorm();
      ++n;
    }
    for (const auto& sg : s.surgeries) {
      const double p = predicted_tracker_only_system_rms_mm(o, sg.T_plan_init);
      pred_sq += p * p * static_cast<double>(s.readings.size() / s.surgeries.size());
    }
  }
  const double measured = std::sqrt(sq / n), predicted = std::sqrt(pred_sq / n);
  EXPECT_GT(predicted, 0.1);
  EXPECT_NEAR(measured / predicted, 1.0, 0.10) << measured << " vs " << predicted;
}

TEST(Experiments, SummariesEqualStatsOfRawReadings) {
  ExperimentOptions o;
  o.seed = 7;
  const SimpleExperiment s = run_simple_condition(o);
  std::vector<std::vector<double>> gs(12), gc(12);
  std::vector<double> as, ac;
  for (const auto& r : s.readings) {
    gs[static_cast<size_t>(r.group)].push_back(r.system_mm.norm());
    gc[static_cast<size_t>(r.group)].push_back(r.conventional_mm.norm());
    as.push_back(r.system_mm.norm());
    ac.push_back(r.conventional_mm.norm());
  }
  for (size_t g = 0; g < 12; ++g) {
    EXPECT_NEAR(s.surgeries[g].system.mean_mm, og::stats::mean(gs[g]), 1e-12);
    EXPECT_NEAR(s.surgeries[g].system.sd_mm, og::stats::standard_deviation(gs[g]), 1e-12);
    EXPECT_NEAR(s.surgeries[g].conventional.mean_mm, og::stats::mean(gc[g]), 1e-12);
    EXPECT_NEAR(s.surgeries[g].t_test.t, og::stats::student_t_test(gs[g], gc[g]).t, 1e-9);
  }
  EXPECT_NEAR(s.system_total.mean_mm, og::stats::mean(as), 1e-12);
  EXPECT_NEAR(s.conventional_total.sd_mm, og::stats::standard_deviation(ac), 1e-12);
  EXPECT_NEAR(s.t_test.p_two_sided, og::stats::student_t_test(as, ac).p_two_sided, 1e-12);
  EXPECT_NEAR(s.anova_system.f, og::stats::one_way_anova(gs).f, 1e-9);
  EXPECT_NEAR(s.anova_conventional.p, og::stats::one_way_anova(gc).p, 1e-12);
  // Per-axis RMS and absolute means by hand.
  double sx = 0, ax = 0;
  for (const auto& r : s.readings) {
    sx += r.system_mm.x() * r.system_mm.x();
    ax += std::fabs(r.system_mm.x());
  }
  EXPECT_NEAR(s.system_total.rms_mm.x(), std::sqrt(sx / static_cast<double>(s.readings.size())), 1e-12);
  EXPECT_NEAR(s.system_total.abs_mean_mm.x(), ax / static_cast<double>(s.readings.size()), 1e-12);
  // Every placement the surgeon accepted showed < threshold (when it did not run out of attempts).
  for (const auto& sg : s.surgeries) EXPECT_LE(sg.attempts, o.noise.max_attempts);

  const ClinicalExperiment c = run_clinical_condition(o);
  std::vector<double> cn;
  for (const auto& r : c.readings) cn.push_back(r.system_mm.norm());
  EXPECT_NEAR(c.total.mean_mm, og::stats::mean(cn), 1e-12);
  EXPECT_NEAR(c.total.sd_mm, og::stats::standard_deviation(cn), 1e-12);
}

TEST(Experiments, DeterministicPerSeedAndChecksOptions) {
  ExperimentOptions o;
  o.seed = 3;
  const auto a = run_simple_condition(o), b = run_simple_condition(o);
  ASSERT_EQ(a.readings.size(), b.readings.size());
  for (size_t i = 0; i < a.readings.size(); ++i) EXPECT_EQ(a.readings[i].system_mm, b.readings[i].system_mm);
  o.seed = 4;
  EXPECT_NE(run_simple_condition(o).readings[0].system_mm, a.readings[0].system_mm);
  o.noise.tracker_marker_rms_mm = -1;
  EXPECT_THROW(run_simple_condition(o), og::ArgumentError);
  EXPECT_THROW(summarize_errors({Eigen::Vector3d::Zero()}), og::ArgumentError);
}
