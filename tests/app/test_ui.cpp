// The window's UI, headless: golden snapshots of each mode, and a responsive UI while jobs run.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <thread>

#include "engine/image.h"
#include "engine/paths.h"
#include "gui.h"
#include "session.h"

namespace fs = std::filesystem;

namespace {

// Snapshot tolerance: llvmpipe renders the same bytes run after run on one machine; this absorbs
// rounding differences between Mesa builds, but not a changed label (a short word is a few hundred
// pixels, 0.03 % of 1280x800), a moved panel or a missing skull. Nothing time-dependent may be
// drawn (no timings, no clocks).
constexpr int kPixelTolerance = 16;
constexpr double kMaxFractionOver = 0.0002;

struct Golden {
  og::app::Mode mode;
  og::StandardView view;
  const char* name;
  bool lefort = false;  ///< with the Le Fort I example plan replayed and a cut previewed
};
const Golden kGoldens[] = {
    {og::app::Mode::Plan, og::StandardView::Frontal, "plan_frontal"},
    {og::app::Mode::Nhp, og::StandardView::LateralLeft, "nhp_lateral-left"},
    {og::app::Mode::Navigate, og::StandardView::Top, "navigate_top"},
    {og::app::Mode::Plan, og::StandardView::LateralRight, "plan_lefort1_lateral-right", true},
};

}  // namespace

TEST(UiSnapshots, EveryModeMatchesItsGoldenImage) {
  const std::string sample = og::sample_case_path();
  ASSERT_TRUE(fs::exists(sample)) << "run tools/fetch-sample.sh";
  const fs::path out_dir = fs::path(OG_BINARY_DIR) / "snapshots";
  fs::create_directories(out_dir);
  std::vector<og::app::SnapshotOptions> list;
  for (const Golden& g : kGoldens) {
    og::app::SnapshotOptions o;
    o.volume = sample;
    o.mode = g.mode;
    o.view = g.view;
    o.width = 1280;
    o.height = 800;
    o.out = (out_dir / (std::string(g.name) + ".png")).string();
    if (g.lefort) {
      o.plan = std::string(OG_SOURCE_DIR) + "/assets/plans/lefort1_sample.ogplan";
      o.preview_cut = true;
      o.cut = {125, -175, 40, 0, 0.15f, 1, 45};  // a second, higher cut being considered
    }
    list.push_back(o);
  }
  og::app::snapshots(list);
  // Guards the comparison below against comparing one picture with itself.
  EXPECT_GT(og::compare_images(og::read_png(list[0].out), og::read_png(list[2].out), kPixelTolerance).fraction_pixels_over, 0.05);
  const char* refresh = std::getenv("OG_REFRESH_GOLDENS");
  for (size_t i = 0; i < list.size(); ++i) {
    const std::string golden = std::string(OG_SOURCE_DIR) + "/tests/golden/" + kGoldens[i].name + ".png";
    if (refresh && std::string(refresh) == "1") {
      fs::copy_file(list[i].out, golden, fs::copy_options::overwrite_existing);
      std::printf("refreshed %s\n", golden.c_str());
      continue;
    }
    ASSERT_TRUE(fs::exists(golden)) << golden << " is missing: refresh with tools/refresh-goldens.sh and look at it";
    const og::Image ref = og::read_png(golden), actual = og::read_png(list[i].out);
    const og::ImageDiff d = og::compare_images(ref, actual, kPixelTolerance);
    const bool ok = d.same_size && d.fraction_pixels_over <= kMaxFractionOver;
    if (!ok && !d.diff.empty()) {
      const std::string diff_path = (out_dir / (std::string(kGoldens[i].name) + "_diff.png")).string();
      og::write_png(d.diff, diff_path);
      ADD_FAILURE() << kGoldens[i].name << ": " << d.fraction_pixels_over * 100 << "% of pixels differ by more than "
                    << kPixelTolerance << " (allowed " << kMaxFractionOver * 100 << "%); actual " << list[i].out << ", diff "
                    << diff_path;
    } else {
      EXPECT_TRUE(ok) << kGoldens[i].name << ": size differs from the golden";
    }
  }
}

TEST(UiResponsiveness, FramesKeepComingWhileTheCaseLoadsAndTheSurfaceIsExtracted) {
  const std::string sample = og::sample_case_path();
  ASSERT_TRUE(fs::exists(sample)) << "run tools/fetch-sample.sh";
  og::app::HeadlessUi ui;
  og::app::Session session;
  session.open_case(sample);
  int frames_while_busy = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::minutes(3);
  while (session.busy() && std::chrono::steady_clock::now() < deadline) {
    ui.frame(session, 640, 400);
    if (session.state().job.running()) ++frames_while_busy;
  }
  ASSERT_FALSE(session.busy()) << "the job did not finish";
  EXPECT_TRUE(session.state().case_data.error.empty()) << session.state().case_data.error;
  ASSERT_NE(session.state().case_data.bone, nullptr);
  // Loading (~0.5 s) and extraction (~0.3 s) take many frame times at 640x400; a UI that waited
  // for the job would build one or two frames while it runs.
  EXPECT_GE(frames_while_busy, 5);
}

TEST(UiErrors, AMissingCaseShowsItsErrorAndTheUiGoesOn) {
  og::app::HeadlessUi ui;
  og::app::Session session;
  session.open_case("/no/such/case.inv3");
  for (int i = 0; i < 200 && session.busy(); ++i) {
    ui.frame(session, 640, 400);
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ui.frame(session, 640, 400);
  EXPECT_NE(session.state().case_data.error.find("/no/such/case.inv3"), std::string::npos) << session.state().case_data.error;
  EXPECT_EQ(session.state().case_data.bone, nullptr);
}
