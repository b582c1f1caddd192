// The plan history is autosaved after every change and offered back to the next session on the
// same case; a save that fails (read-only folder, file-size limit) keeps the plan in memory.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>

#include <filesystem>
#include <string>

#include "ui_test_support.h"
#include "../engine/test_support.h"
#include "engine/paths.h"
#include "gui.h"
#include "planning/plan_script.h"
#include "session.h"
#include "engine/volume_io.h"

namespace fs = std::filesystem;

namespace {

void settle(og::app::HeadlessUi& ui, og::app::Session& session) { og::test::settle(ui, session, 640, 400); }

namespace act = og::app::plan_action;

og::plan::OpLandmark landmark(const std::string& name, double z) { return {name, Eigen::Vector3d(120, -190, z)}; }

}  // namespace

TEST(Autosave, ASessionEndedWithoutSavingIsOfferedBackAndRecoversTheWholeHistory) {
  OG_REQUIRE_SAMPLE(sample);
  og::test::TempFolder dir;
  og::app::HeadlessUi ui;
  std::string autosave;
  {
    og::app::Session s1;
    s1.state().autosave_dir = dir.file("autosave");
    s1.open_case(sample);  // (resets the plan state)
    s1.plan().state().script_path = dir.file("plan.ogplan");
    settle(ui, s1);
    s1.plan_push(landmark("N", 70));
    s1.plan_push(landmark("ANS", 40));
    s1.plan_push(landmark("PNS", 38));
    s1.plan_apply(act::Undo{});  // the undone tail is part of the history
    settle(ui, s1);
    autosave = s1.plan().state().autosave_path;
    EXPECT_EQ(s1.plan().state().autosave_error, "");
    // The session ends here without a save (no exit handler writes anything: the autosave was
    // written at each change, so a SIGKILL would leave the same file).
  }
  ASSERT_TRUE(fs::exists(autosave)) << autosave;
  const std::string text = og::test::read_bytes(autosave);
  EXPECT_NE(text.find("# applied 2\n"), std::string::npos) << text;
  EXPECT_EQ(og::plan::parse_script(text).size(), 3u) << text;

  og::app::Session s2;
  s2.state().autosave_dir = dir.file("autosave");
  s2.open_case(sample);  // (resets the plan state)
  s2.plan().state().script_path = dir.file("plan.ogplan");
  settle(ui, s2);
  og::app::PlanState& p = s2.plan().state();
  ASSERT_TRUE(p.recover_ops.has_value());
  EXPECT_EQ(*p.recover_ops, 3u);
  EXPECT_FALSE(p.recover_time.empty());
  s2.plan_apply(act::Recover{});
  settle(ui, s2);
  ASSERT_EQ(p.ops.size(), 3u);
  EXPECT_EQ(p.applied, 2u);
  EXPECT_EQ(og::plan::to_text(p.ops[2].op), og::plan::to_text(og::plan::Op(landmark("PNS", 38))));
  ASSERT_TRUE(p.result) << p.message;
  ASSERT_NE(p.result->landmarks.find("ANS"), nullptr);
  EXPECT_NEAR(p.result->landmarks.find("ANS")->p_ct_mm.z(), 40.0, 1e-4);
  EXPECT_EQ(p.result->landmarks.find("PNS"), nullptr);  // still undone
  s2.plan_apply(act::Redo{});
  settle(ui, s2);
  ASSERT_NE(p.result->landmarks.find("PNS"), nullptr);

  // Saved: the plan file is newer than the autosave, so the next session offers nothing.
  s2.plan_apply(act::Save{});
  settle(ui, s2);
  og::app::Session s3;
  s3.state().autosave_dir = dir.file("autosave");
  s3.open_case(sample);  // (resets the plan state)
  s3.plan().state().script_path = dir.file("plan.ogplan");
  settle(ui, s3);
  EXPECT_FALSE(s3.plan().state().recover_ops.has_value());
}

TEST(Autosave, DiscardRemovesTheAutosaveAndAChangeWhileOfferedDoesNotOverwriteIt) {
  OG_REQUIRE_SAMPLE(sample);
  og::test::TempFolder dir;
  og::app::HeadlessUi ui;
  {
    og::app::Session s1;
    s1.state().autosave_dir = dir.file("autosave");
    s1.open_case(sample);
    settle(ui, s1);
    s1.plan_push(landmark("N", 70));
    settle(ui, s1);
  }
  og::app::Session s2;
  s2.state().autosave_dir = dir.file("autosave");
  s2.open_case(sample);  // (resets the plan state)
  s2.plan().state().script_path = dir.file("none.ogplan");
  settle(ui, s2);
  og::app::PlanState& p = s2.plan().state();
  ASSERT_TRUE(p.recover_ops.has_value());
  const std::string before = og::test::read_bytes(p.autosave_path);
  s2.plan_push(landmark("ANS", 40));  // while the offer is up the old work stays on disk
  settle(ui, s2);
  EXPECT_EQ(og::test::read_bytes(p.autosave_path), before);
  s2.plan_apply(act::DiscardAutosave{});
  EXPECT_FALSE(p.recover_ops.has_value());
  settle(ui, s2);  // the removal is on the I/O thread
  EXPECT_FALSE(fs::exists(p.autosave_path));
  s2.plan_push(landmark("PNS", 38));  // from now on every change is autosaved again
  settle(ui, s2);
  EXPECT_EQ(og::plan::parse_script(og::test::read_bytes(p.autosave_path)).size(), 2u);
}

TEST(PlanSaveFaults, AReadOnlyFolderOrAFileSizeLimitKeepsThePlanInMemoryAndSaysWhy) {
  OG_REQUIRE_SAMPLE(sample);
  og::test::TempFolder dir;  // root's 0755: nobody cannot write in it
  // The controller on its own, its replay and file work inline: the save runs on this thread (and
  // in the child below), under the limits set here.
  og::app::PlanController c;
  og::app::PlanContext ctx;
  ctx.volume = std::make_shared<const og::Volume>(og::read_volume(sample));
  ctx.case_path = sample;
  c.apply(act::AddOps{{landmark("N", 70), landmark("ANS", 40)}}, ctx);
  c.apply(act::Undo{}, ctx);
  const og::app::PlanState& p = c.state();
  ASSERT_TRUE(p.result) << p.message;
  const std::string target = dir.file("plan.ogplan");

  // Read-only folder (root ignores permissions: the save runs as nobody in a child).
  const std::string ro = og::test::run_as_nobody([&] {
    c.apply(act::Save{target}, ctx);
    const auto& q = c.state();
    return q.message + "|" + std::to_string(q.ops.size()) + "|" + std::to_string(q.applied) + "|" + (q.result ? "result" : "none");
  });
  if (ro.rfind("SKIP", 0) != 0) {
    EXPECT_NE(ro.find("Not saved: " + target + ": cannot create a file in folder"), std::string::npos) << ro;
    EXPECT_NE(ro.find("Permission denied"), std::string::npos) << ro;
    EXPECT_NE(ro.find("|2|1|result"), std::string::npos) << ro;
  }
  EXPECT_FALSE(fs::exists(target));

  // A file-size limit (what a full disk looks like to write(): EFBIG here, ENOSPC there).
  ::signal(SIGXFSZ, SIG_IGN);
  rlimit old{};
  ::getrlimit(RLIMIT_FSIZE, &old);
  const rlimit lim{16, old.rlim_max};
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &lim), 0);
  c.apply(act::Save{target}, ctx);
  ::setrlimit(RLIMIT_FSIZE, &old);
  ::signal(SIGXFSZ, SIG_DFL);
  EXPECT_NE(p.message.find("Not saved: " + target + ": file too large while writing"), std::string::npos) << p.message;
  EXPECT_EQ(p.ops.size(), 2u);
  EXPECT_EQ(p.applied, 1u);
  EXPECT_TRUE(p.result);
  EXPECT_FALSE(fs::exists(target));
  EXPECT_EQ(dir.entries(), std::vector<std::string>{});  // no temporary file either
  c.apply(act::Save{target}, ctx);  // and once space is back, the same plan saves
  const auto saved = og::plan::parse_script(og::test::read_bytes(target));
  ASSERT_EQ(saved.size(), 2u) << p.message;  // the case's load line, then the applied operation
  EXPECT_TRUE(std::holds_alternative<og::plan::OpLoad>(saved.front().op));
}
