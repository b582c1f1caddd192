// The simulated accuracy experiments: zero noise gives zero error; tracker noise alone (worst case,
// and jitter with the hold-still averaging) matches the first-order prediction built from
// predicted_tre_mm; each source of the error budget is zero with its figure; the systematic field
// cancels as the move shrinks; the summaries equal engine stats recomputed on the raw readings;
// determinism per seed.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "engine/error.h"
#include "engine/stats.h"
#include "navigation/experiments.h"

using namespace og::nav;

TEST(Experiments, ZeroNoiseGivesZeroError) {
  for (const TrackerModel m : {TrackerModel::Realistic, TrackerModel::WorstCase}) {
    ExperimentOptions o;
    o.noise = NoiseModel::none();
    o.noise.tracker = m;
    const SimpleExperiment s = run_simple_condition(o);
    ASSERT_EQ(s.surgeries.size(), 12u);
    ASSERT_EQ(s.readings.size(), 12u * 6u * 5u);
    for (const auto& r : s.readings) {
      EXPECT_LT(r.system_mm.norm(), 1e-9);
      EXPECT_LT(r.conventional_mm.norm(), 1e-9);
      EXPECT_LT(r.true_mm.norm(), 1e-9);
    }
    const ClinicalExperiment c = run_clinical_condition(o);
    ASSERT_EQ(c.readings.size(), 7u * 8u * 5u);
    for (const auto& r : c.readings) EXPECT_LT(r.system_mm.norm() + r.true_mm.norm(), 1e-9);
  }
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

namespace {
// Measured over seeds against predicted_tracker_only_system_rms_mm, tracker noise only.
std::pair<double, double> measured_and_predicted(ExperimentOptions o) {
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
  return {std::sqrt(sq / n), std::sqrt(pred_sq / n)};
}
}  // namespace

TEST(Experiments, WorstCaseTrackerNoiseOnlyMatchesPrediction) {
  ExperimentOptions o;
  o.noise = NoiseModel::worst_case().silenced();
  o.noise.tracker_marker_rms_mm = 0.25;
  o.measurements = 40;
  const auto [measured, predicted] = measured_and_predicted(o);
  std::printf("worst case 0.25 mm, one frame: system RMS %.4f mm, predicted %.4f mm\n", measured, predicted);
  EXPECT_GT(predicted, 0.1);
  EXPECT_NEAR(measured / predicted, 1.0, 0.10) << measured << " vs " << predicted;
}

// Jitter alone, averaged over the hold (31 frames at 60 Hz over 0.5 s): the first-order prediction
// with each term divided by the frame count.
TEST(Experiments, JitterAloneMatchesTheFirstOrderPredictionOfTheAveragedReadings) {
  ExperimentOptions o;
  o.noise = NoiseModel::none();
  o.noise.jitter_rms_mm = 0.09;
  o.measurements = 40;
  ASSERT_EQ(o.noise.hold_frames(), 31);
  const auto [measured, predicted] = measured_and_predicted(o);
  std::printf("jitter 0.09 mm, 31 frames: system RMS %.4f mm, predicted %.4f mm\n", measured, predicted);
  EXPECT_GT(predicted, 0.005);
  EXPECT_NEAR(measured / predicted, 1.0, 0.10) << measured << " vs " << predicted;
}

// Each source of the budget gives no error when its figure is zero, and some when it is not; with
// the surgeon's hand alone the guide shows exactly the true error.
TEST(Experiments, EachSourceOfTheBudgetIsZeroWhenItsFigureIsZero) {
  ExperimentOptions o;
  o.measurements = 2;
  o.fiducials = 4;
  const auto budget = error_budget(o);
  ASSERT_EQ(budget.size(), 7u);
  EXPECT_EQ(budget.front().source, "tracker jitter");
  EXPECT_EQ(budget.back().source, "all together");
  for (const auto& b : budget) {
    EXPECT_GT(b.system.mean_mm + b.conventional.mean_mm, 1e-4) << b.source;
    if (b.source.find("hand") != std::string::npos) {
      EXPECT_NEAR(b.system.mean_mm, b.truth.mean_mm, 1e-9);
      EXPECT_GT(b.truth.mean_mm, 0.05);
    } else if (b.source != "all together") {
      EXPECT_LT(b.truth.mean_mm, 1e-9) << b.source << ": only the surgeon moves the maxilla off the plan";
    }
  }
  o.noise = NoiseModel::none();
  for (const auto& b : error_budget(o)) {
    EXPECT_LT(b.system.max_mm, 1e-9) << b.source;
    EXPECT_LT(b.truth.max_mm, 1e-9) << b.source;
    EXPECT_LT(b.conventional.max_mm, 1e-9) << b.source;
  }
}

// A smooth distortion that is constant during the surgery cancels in the guide's relative
// measurement: its error grows with the move (1, 3, 10 mm and degrees) and vanishes with it.
TEST(Experiments, TheSystematicFieldAloneErrsLessTheSmallerTheMove) {
  ExperimentOptions o;
  o.noise = NoiseModel::none();
  o.noise.systematic_rms_mm = 0.25;
  std::vector<double> mean;
  for (double move : {1.0, 3.0, 10.0}) {
    o.move_mm = o.move_deg = move;
    double sum = 0;
    for (std::uint64_t seed = 1; seed <= 3; ++seed) {
      o.seed = seed;
      sum += run_simple_condition(o).system_total.mean_mm;
    }
    mean.push_back(sum / 3);
  }
  std::printf("systematic field alone: system error %.4f / %.4f / %.4f mm at 1 / 3 / 10 mm and degrees\n", mean[0], mean[1], mean[2]);
  EXPECT_LT(mean[0], mean[1]);
  EXPECT_LT(mean[1], mean[2]);
  EXPECT_GT(mean[2] / mean[0], 3.0) << mean[0] << " " << mean[2];
  EXPECT_LT(mean[0], 0.02) << "a 0.25 mm RMS field, 1 mm move";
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
  o.noise.tracker_marker_rms_mm = 0.25;
  o.noise.frame_rate_hz = 0;
  EXPECT_THROW(run_simple_condition(o), og::ArgumentError);
  EXPECT_THROW(summarize_errors({Eigen::Vector3d::Zero()}), og::ArgumentError);
}
