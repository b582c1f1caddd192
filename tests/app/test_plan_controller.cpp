// Plan mode's controller (app/plan_controller.h) on its own, without a window or a GL context:
// actions in, state out. The case is two 20 mm boxes of bone 2 mm apart (closed-form centroids
// and moves); the replay and the file work run inline, or held back to run in another order.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "../engine/test_support.h"
#include "engine/file_io.h"
#include "engine/volume_io.h"
#include "planning/plan_history.h"
#include "planning/plan_replay.h"
#include "planning/plan_script.h"
#include "plan_controller.h"

namespace {

namespace fs = std::filesystem;
namespace act = og::app::plan_action;
using og::app::PlanContext;
using og::app::PlanController;
using og::app::PlanState;

// Two 20 x 20 x 20 mm boxes of bone (1000 HU) in air, 1 mm voxels, along CT x with a 2 mm gap
// (x = 5..24 and 27..46).
std::shared_ptr<const og::Volume> two_boxes() {
  auto v = std::make_shared<og::Volume>();
  v->dims = {52, 30, 30};
  v->voxels.assign(v->voxel_count(), int16_t(-1000));
  for (int k = 5; k < 25; ++k)
    for (int j = 5; j < 25; ++j)
      for (int i = 5; i < 47; ++i)
        if (i < 25 || i >= 27) v->voxels[v->index(i, j, k)] = 1000;
  return v;
}

PlanContext boxes_context(const std::string& autosave_dir = "") {
  PlanContext c;
  c.volume = two_boxes();
  c.case_path = "/cases/two-boxes.nii.gz";
  c.bone_iso_hu = 500.0f;
  c.autosave_dir = autosave_dir;
  return c;
}

og::plan::OpLandmark landmark(const std::string& name, double x, double y, double z) {
  return {name, Eigen::Vector3d(x, y, z)};
}

// Splits the boxes (landmark A in the left box, B in the right one) and selects the left box.
void split_and_select_left(PlanController& c, const PlanContext& ctx) {
  c.apply(act::AddOps{{landmark("A", 10, 15, 15), landmark("B", 40, 15, 15)}}, ctx);
  og::app::PlanFields f = c.state();
  f.min_fragment_mm3 = 1.0f;
  c.apply(act::SetFields{f}, ctx);
  c.apply(act::Split{}, ctx);
  ASSERT_TRUE(c.state().result) << c.state().message;
  ASSERT_EQ(c.state().result->segments.size(), 2u) << c.state().message;
  for (size_t i = 0; i < 2; ++i)
    if (c.state().result->segments[i].centroid_mm.x() < 25) c.apply(act::SelectSegment{int(i)}, ctx);
  ASSERT_GE(c.state().selected_segment, 0);
}

TEST(PlanController, TheFirstCutBringsTheSurfaceThresholdAndNudgesAddUpIntoOneMove) {
  PlanController c;
  const PlanContext ctx = boxes_context();
  // Nothing is added without a case.
  c.apply(act::AddOps{{landmark("A", 10, 15, 15)}}, PlanContext{});
  EXPECT_TRUE(c.state().ops.empty());
  EXPECT_NE(c.state().message.find("Open a case"), std::string::npos);

  split_and_select_left(c, ctx);
  const PlanState& p = c.state();
  ASSERT_EQ(p.ops.size(), 4u);  // A, B, then the threshold the split needs, then the split
  const auto* t = std::get_if<og::plan::OpThreshold>(&p.ops[2].op);
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->lo_hu, 500.0);
  EXPECT_TRUE(std::holds_alternative<og::plan::OpSplit>(p.ops[3].op));
  // The left box's centroid: x = 5..24 -> 14.5 (closed form).
  EXPECT_NEAR(p.result->segments[size_t(p.selected_segment)].centroid_mm.x(), 14.5, 1e-9);

  // Named by a point on it; the name follows through the replay.
  og::app::PlanFields f = p;
  f.segment_name_field = "left";
  c.apply(act::SetFields{f}, ctx);
  c.apply(act::NameSelected{}, ctx);
  ASSERT_TRUE(std::holds_alternative<og::plan::OpName>(p.ops.back().op)) << p.message;
  EXPECT_NE(p.result->find_segment("left"), nullptr) << p.message;

  // Two nudges of +1 mm along the anatomical x (toward the patient's right = CT -x): one operation,
  // landmark A (on the left box) 2 mm toward CT -x.
  const size_t n0 = p.ops.size();
  c.apply(act::Nudge{0, 1.0f}, ctx);
  c.apply(act::Nudge{0, 1.0f}, ctx);
  ASSERT_EQ(p.ops.size(), n0 + 1);
  const auto* m = std::get_if<og::plan::OpMove>(&p.ops.back().op);
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->segment, "left");
  EXPECT_EQ(m->translation_mm, Eigen::Vector3d(2, 0, 0));
  ASSERT_NE(p.result->landmarks.find("A"), nullptr);
  EXPECT_NEAR(p.result->landmarks.find("A")->p_ct_mm.x(), 8.0, 1e-9);
  EXPECT_NEAR(p.result->landmarks.find("B")->p_ct_mm.x(), 40.0, 1e-9);
  // Back to where it was: the operation goes.
  c.apply(act::Nudge{0, -2.0f}, ctx);
  EXPECT_EQ(p.ops.size(), n0);
  EXPECT_NEAR(p.result->landmarks.find("A")->p_ct_mm.x(), 10.0, 1e-9);
  // Undo and redo move the applied count; a new operation drops the undone ones.
  c.apply(act::Undo{}, ctx);
  EXPECT_EQ(p.applied, n0 - 1);
  EXPECT_EQ(p.result->find_segment("left"), nullptr);
  c.apply(act::Redo{}, ctx);
  EXPECT_NE(p.result->find_segment("left"), nullptr);
  c.apply(act::Undo{}, ctx);
  c.apply(act::AddOps{{landmark("C", 40, 15, 22)}}, ctx);
  EXPECT_EQ(p.ops.size(), n0);
  EXPECT_TRUE(std::holds_alternative<og::plan::OpLandmark>(p.ops.back().op));
}

TEST(PlanController, ThreeClicksOnTheBoneFillThePlaneAndTheTypedPlaneNudges) {
  PlanController c;
  const PlanContext ctx = boxes_context();
  // No tool: a click is not taken. Points from a slice are not taken either.
  EXPECT_FALSE(c.apply(act::Click{{0, 0, 0}, true}, ctx).took_click);
  c.apply(act::ToggleTool{PlanState::Tool::PlanePoints}, ctx);
  EXPECT_FALSE(c.apply(act::Click{{0, 0, 0}, false}, ctx).took_click);
  for (const Eigen::Vector3f& q : {Eigen::Vector3f(10, 5, 30), Eigen::Vector3f(40, 5, 30), Eigen::Vector3f(25, 25, 30)})
    EXPECT_TRUE(c.apply(act::Click{q, true}, ctx).took_click);
  const PlanState& p = c.state();
  EXPECT_EQ(p.tool, PlanState::Tool::None);
  // The plane z = 30 through the centroid (25, 11.67, 30), normal superior, radius 1.5 x the
  // farthest point's distance from the centroid.
  EXPECT_NEAR(p.cut_point_mm[0], 25.0f, 1e-4f);
  EXPECT_NEAR(p.cut_point_mm[1], 35.0f / 3.0f, 1e-4f);
  EXPECT_NEAR(p.cut_normal[2], 1.0f, 1e-6f);
  EXPECT_NEAR(p.cut_radius_mm, 1.5f * std::hypot(15.0f, 20.0f / 3.0f), 1e-3f);
  EXPECT_TRUE(p.preview_cut);
  EXPECT_TRUE(p.ops.empty()) << "nothing is cut until Cut";

  // The typed plane: 1 mm along its (normalised) normal; tilted by 2 degrees.
  og::app::PlanFields f = p;
  f.cut_point_mm = {1, 2, 3};
  f.cut_normal = {0, 0, 2};
  c.apply(act::SetFields{f}, ctx);
  c.apply(act::NudgePlane{1.0f, 0, 0, true}, ctx);
  EXPECT_FLOAT_EQ(p.cut_point_mm[2], 4.0f);
  EXPECT_FLOAT_EQ(p.cut_point_mm[0], 1.0f);
  c.apply(act::NudgePlane{0, 2.0f, 0, false}, ctx);
  const Eigen::Vector3f n(p.cut_normal.data());
  EXPECT_NEAR(n.norm(), 1.0f, 1e-6f);
  EXPECT_NEAR(std::acos(std::min(1.0f, n.dot(Eigen::Vector3f(0, 0, 1)))) * 180.0f / 3.14159265f, 2.0f, 1e-3f);
  // Cut: the typed plane becomes an operation, after the threshold it needs (z = 4 passes under the
  // boxes: the cut replays and splits nothing).
  c.apply(act::CutPlane{}, ctx);
  ASSERT_EQ(p.ops.size(), 2u);
  EXPECT_TRUE(std::holds_alternative<og::plan::OpCutPlane>(p.ops[1].op));
  EXPECT_FALSE(p.preview_cut);
  // Focus is the view's: it comes back as an effect.
  EXPECT_TRUE(c.apply(act::Focus{}, ctx).focus_selected);
}

TEST(PlanController, ALateReplayIsDroppedForANewerOneOrAnotherCase) {
  std::vector<std::pair<std::string, og::app::Job>> held;
  PlanController c([&](const std::string& label, og::app::Job job) { held.emplace_back(label, std::move(job)); });
  const PlanContext ctx = boxes_context();
  auto run = [&](size_t i) {
    og::Progress progress;
    if (auto apply = held[i].second(progress)) apply();
  };
  c.apply(act::AddOps{{landmark("A", 10, 15, 15)}}, ctx);
  c.apply(act::AddOps{{landmark("B", 40, 15, 15)}}, ctx);
  ASSERT_EQ(held.size(), 2u);
  EXPECT_EQ(held[0].first, "Replaying the plan");
  run(1);  // the newer replay first
  ASSERT_TRUE(c.state().result);
  EXPECT_NE(c.state().result->landmarks.find("B"), nullptr);
  run(0);  // then the older one: dropped
  EXPECT_NE(c.state().result->landmarks.find("B"), nullptr);
  // Another case: the last one's replay does not land in it.
  c.apply(act::AddOps{{landmark("C", 40, 15, 22)}}, ctx);
  c.reset();
  run(2);
  EXPECT_FALSE(c.state().result);
  EXPECT_TRUE(c.state().ops.empty());
}

TEST(PlanController, AnAutosaveNewerThanTheSavedPlanIsOfferedKeptWhileOfferedAndRecovered) {
  og::test::TempFolder dir;
  const PlanContext ctx = boxes_context(dir.file("autosave"));
  std::string autosave;
  {
    PlanController c1;
    c1.state().script_path = dir.file("plan.ogplan");
    c1.update(ctx);
    EXPECT_FALSE(c1.state().recover_ops) << "nothing to offer yet";
    c1.apply(act::AddOps{{landmark("A", 10, 15, 15)}}, ctx);
    c1.apply(act::AddOps{{landmark("B", 40, 15, 15)}}, ctx);
    c1.apply(act::Undo{}, ctx);
    autosave = c1.state().autosave_path;
    EXPECT_EQ(c1.state().autosave_error, "");
  }
  EXPECT_EQ(autosave, og::plan::autosave_file(dir.file("autosave"), ctx.case_path));
  const og::plan::PlanHistory h = og::plan::read_plan_history(autosave);
  EXPECT_EQ(h.ops.size(), 2u);
  EXPECT_EQ(h.applied, 1u);

  PlanController c2;
  c2.state().script_path = dir.file("plan.ogplan");
  c2.update(ctx);
  ASSERT_TRUE(c2.state().recover_ops);
  EXPECT_EQ(*c2.state().recover_ops, 2u);
  EXPECT_EQ(c2.state().recover_time.size(), 19u);  // YYYY-MM-DD HH:MM:SS
  // A change while the offer is up leaves the only copy of that work alone.
  const std::string before = og::test::read_bytes(autosave);
  c2.apply(act::AddOps{{landmark("C", 40, 15, 22)}}, ctx);
  EXPECT_EQ(og::test::read_bytes(autosave), before);
  c2.apply(act::Recover{}, ctx);
  EXPECT_FALSE(c2.state().recover_ops);
  ASSERT_EQ(c2.state().ops.size(), 2u);
  EXPECT_EQ(c2.state().applied, 1u);
  ASSERT_TRUE(c2.state().result);
  EXPECT_NE(c2.state().result->landmarks.find("A"), nullptr);
  EXPECT_EQ(c2.state().result->landmarks.find("B"), nullptr);  // still undone
  // Saved: the plan file is newer than the autosave, so the next case offers nothing.
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // mtimes apart
  c2.apply(act::Save{}, ctx);
  EXPECT_NE(c2.state().message.find("Saved 1 operations"), std::string::npos) << c2.state().message;
  PlanController c3;
  c3.state().script_path = dir.file("plan.ogplan");
  c3.update(ctx);
  EXPECT_FALSE(c3.state().recover_ops);
  // Discard removes it.
  { std::ofstream(autosave, std::ios::app) << ""; }
  PlanController c4;
  c4.state().script_path = dir.file("none.ogplan");
  c4.update(ctx);
  ASSERT_TRUE(c4.state().recover_ops);
  c4.apply(act::DiscardAutosave{}, ctx);
  EXPECT_FALSE(c4.state().recover_ops);
  EXPECT_FALSE(fs::exists(autosave));
}

TEST(PlanController, ABrokenPlanFileNamesItsLineAndKeepsThePlanThere) {
  og::test::TempFolder dir;
  PlanController c;
  const PlanContext ctx = boxes_context();
  c.apply(act::AddOps{{landmark("A", 10, 15, 15)}}, ctx);
  { std::ofstream(dir.file("bad.ogplan")) << "landmark B 40 15 15\nsplit min-fragment banana\n"; }
  c.apply(act::Load{dir.file("bad.ogplan")}, ctx);
  EXPECT_NE(c.state().message.find("Not loaded"), std::string::npos) << c.state().message;
  EXPECT_NE(c.state().message.find("line 2"), std::string::npos) << c.state().message;
  ASSERT_EQ(c.state().ops.size(), 1u);
  ASSERT_TRUE(c.state().result);
  EXPECT_NE(c.state().result->landmarks.find("A"), nullptr);
  // A good one replaces the plan; its relative files are its neighbours.
  { std::ofstream(dir.file("good.ogplan")) << "landmark B 40 15 15\nlandmark C 40 15 22\n"; }
  c.apply(act::Load{dir.file("good.ogplan")}, ctx);
  EXPECT_EQ(c.state().ops.size(), 2u);
  EXPECT_EQ(c.state().base_dir, fs::path(dir.file("good.ogplan")).parent_path().lexically_normal().string());
  EXPECT_EQ(c.state().result->landmarks.find("A"), nullptr);
  // Fields change nothing else.
  og::app::PlanFields f = c.state();
  f.cut_radius_mm = 12.5f;
  f.script_path = "elsewhere.ogplan";
  c.apply(act::SetFields{f}, ctx);
  EXPECT_EQ(c.state().cut_radius_mm, 12.5f);
  EXPECT_EQ(c.state().ops.size(), 2u);
  // A mesh that is not there is not imported (no operation); the message names the path.
  f.import_path = dir.file("missing.stl");
  c.apply(act::SetFields{f}, ctx);
  c.apply(act::ImportSegment{}, ctx);
  EXPECT_EQ(c.state().ops.size(), 2u);
  EXPECT_NE(c.state().message.find("missing.stl"), std::string::npos) << c.state().message;
}


TEST(PlanController, ASavedPlanNamesItsCtSoThatItReplaysAloneAndLoadingKeepsTheCasesNhpFrame) {
  og::test::TempFolder dir;
  PlanContext ctx = boxes_context();
  ctx.case_path = dir.file("two-boxes.nii.gz");
  og::write_nifti(*ctx.volume, ctx.case_path);
  PlanController c;
  split_and_select_left(c, ctx);
  c.apply(act::Save{dir.file("plan.ogplan")}, ctx);
  EXPECT_NE(c.state().message.find("Saved 4 operations"), std::string::npos) << c.state().message;

  // The file starts with the CT it was made on, so the plan replays on its own (as `plan run`
  // does, no volume given) to the same segments.
  const auto ops = og::plan::parse_script(og::read_whole_file(dir.file("plan.ogplan")));
  ASSERT_FALSE(ops.empty());
  const auto* load = std::get_if<og::plan::OpLoad>(&ops.front().op);
  ASSERT_NE(load, nullptr);
  EXPECT_TRUE(fs::equivalent(load->path, ctx.case_path)) << load->path;
  og::plan::ReplayOptions opt;
  opt.surfaces = false;
  const og::plan::CaseResult alone = og::plan::replay(ops, opt);
  ASSERT_EQ(alone.segments.size(), c.state().result->segments.size());
  for (size_t i = 0; i < alone.segments.size(); ++i) EXPECT_EQ(alone.segments[i].voxels, c.state().result->segments[i].voxels);
  // The window's history itself has no load line (the open case is its CT).
  EXPECT_FALSE(std::holds_alternative<og::plan::OpLoad>(c.state().ops.front().op));

  // An NHP frame applied to the case after that save survives loading the plan again.
  og::plan::OpFrame frame;
  frame.nhp = true;
  frame.R_anat_ct = Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()).toRotationMatrix() * Eigen::Vector3d(-1, -1, 1).asDiagonal();
  c.apply(act::AddOps{{frame}}, ctx);
  c.apply(act::Load{dir.file("plan.ogplan")}, ctx);
  EXPECT_NE(c.state().message.find("NHP frame applied to this case is kept"), std::string::npos) << c.state().message;
  ASSERT_TRUE(std::holds_alternative<og::plan::OpFrame>(c.state().ops.back().op));
  EXPECT_TRUE(c.state().result->frame.T_anat_ct.linear().isApprox(frame.R_anat_ct, 1e-12));
  EXPECT_EQ(c.state().message.find("not the open case"), std::string::npos) << c.state().message;

  // The same plan on another case loads, and says that it was made on another CT.
  PlanController other;
  PlanContext elsewhere = ctx;
  elsewhere.case_path = dir.file("another.nii.gz");
  og::write_nifti(*ctx.volume, elsewhere.case_path);
  other.apply(act::Load{dir.file("plan.ogplan")}, elsewhere);
  EXPECT_NE(other.state().message.find("not the open case"), std::string::npos) << other.state().message;
  EXPECT_EQ(other.state().result->segments.size(), 2u);
}


TEST(PlanController, TheStepsFollowTheWorkAndTheLandmarkListGoesOnToTheNextUnplacedOne) {
  og::test::TempFolder dir;
  PlanController c;
  PlanContext ctx = boxes_context();
  ctx.case_path = dir.file("two-boxes.nii.gz");
  og::write_nifti(*ctx.volume, ctx.case_path);
  const PlanState& p = c.state();
  using og::app::PlanStep;
  auto done = [&] { return og::app::plan_steps_done(p, true); };
  auto is_done = [&](PlanStep s) { return done()[size_t(s)]; };
  EXPECT_FALSE(og::app::plan_steps_done(p, false)[size_t(PlanStep::Case)]);
  EXPECT_EQ(og::app::suggested_plan_step(og::app::plan_steps_done(p, false)), PlanStep::Case);
  EXPECT_EQ(og::app::suggested_plan_step(done()), PlanStep::Landmarks);

  // Placing the chosen standard landmark moves the choice on to the next one not placed; one
  // already placed is skipped.
  const auto& standard = og::plan::standard_landmarks();
  auto index_of = [&](const char* name) {
    for (size_t i = 0; i < standard.size(); ++i)
      if (standard[i].name == name) return int(i);
    return -1;
  };
  c.apply(act::AddOps{{landmark(std::string(standard[1].name), 12, 8, 12)}}, ctx);  // the second one, by hand
  og::app::PlanFields f = p;
  f.landmark_choice = 0;
  f.typed_landmark_mm = {25, 6, 10};
  c.apply(act::SetFields{f}, ctx);
  c.apply(act::PlaceTypedLandmark{}, ctx);
  ASSERT_NE(p.result->landmarks.find(standard[0].name), nullptr) << p.message;
  EXPECT_EQ(p.landmark_choice, 2) << "the next unplaced after the first (the second is placed)";
  // Clicked the same way: U6-R, then U6-L, then U1 (the Le Fort I template's).
  for (const char* name : {"U6-R", "U6-L", "U1"}) {
    f = p;
    f.landmark_choice = index_of(name);
    c.apply(act::SetFields{f}, ctx);
    c.apply(act::ToggleTool{PlanState::Tool::PlaceLandmark}, ctx);
    const Eigen::Vector3f at = std::string(name) == "U1" ? Eigen::Vector3f(25, 6, 10) + Eigen::Vector3f(0, 0, 1)
                               : std::string(name) == "U6-R" ? Eigen::Vector3f(12, 15, 10) : Eigen::Vector3f(38, 15, 10);
    c.apply(act::Click{at, true}, ctx);
    EXPECT_NE(p.result->landmarks.find(name), nullptr) << p.message;
    EXPECT_NE(p.landmark_choice, index_of(name));
    EXPECT_EQ(p.result->landmarks.find(standard[size_t(p.landmark_choice)].name), nullptr) << "the choice is one not placed";
  }
  EXPECT_TRUE(is_done(PlanStep::Landmarks));
  EXPECT_EQ(og::app::suggested_plan_step(done()), PlanStep::Osteotomy);

  // A template previewed: its cuts with the typed kerf and height, nothing added to the plan.
  const size_t n_ops = p.ops.size();
  f = p;
  f.template_kerf_mm = 1.5f;
  f.template_height_mm = 12.0f;
  c.apply(act::SetFields{f}, ctx);
  c.apply(act::PreviewTemplate{og::plan::OpTemplate::Kind::LeFort1}, ctx);
  ASSERT_EQ(p.template_cuts.size(), 2u) << p.template_problem;
  EXPECT_EQ(p.ops.size(), n_ops);
  const auto& h = std::get<og::plan::OpCutPlane>(p.template_cuts[0]);
  EXPECT_DOUBLE_EQ(h.kerf_mm, 1.5);
  // 12 mm above the plane of U1, U6-L and U6-R (closed form: that plane's normal and offset).
  const Eigen::Vector3d u1(25, 6, 11), u6r(12, 15, 10), u6l(38, 15, 10);
  Eigen::Vector3d n = (u6l - u1).cross(u6r - u1).normalized();
  if (n.z() < 0) n = -n;
  EXPECT_NEAR(n.dot(h.point_mm - u1), 12.0, 0.02);
  // Editing the height moves the preview at once.
  f = p;
  f.template_height_mm = 14.0f;
  c.apply(act::SetFields{f}, ctx);
  EXPECT_NEAR(n.dot(std::get<og::plan::OpCutPlane>(p.template_cuts[0]).point_mm - u1), 14.0, 0.02);
  // Another template that lacks its landmarks says which.
  c.apply(act::PreviewTemplate{og::plan::OpTemplate::Kind::MandibleSeparation}, ctx);
  EXPECT_TRUE(p.template_cuts.empty());
  EXPECT_NE(p.template_problem.find("L1"), std::string::npos) << p.template_problem;
  // Applied: the cuts with those values go into the plan, and the preview goes.
  c.apply(act::ApplyTemplate{og::plan::OpTemplate::Kind::LeFort1}, ctx);
  EXPECT_FALSE(p.template_preview.has_value());
  size_t cuts = 0;
  for (const auto& o : p.ops)
    if (const auto* cp = std::get_if<og::plan::OpCutPlane>(&o.op)) {
      ++cuts;
      EXPECT_DOUBLE_EQ(cp->kerf_mm, 1.5);
    }
  EXPECT_EQ(cuts, 2u);
  EXPECT_TRUE(is_done(PlanStep::Osteotomy));

  // Segments, then a move, then its check (no collision), then the export.
  f = p;
  f.min_fragment_mm3 = 1.0f;
  c.apply(act::SetFields{f}, ctx);
  c.apply(act::Split{}, ctx);
  ASSERT_GE(p.result->segments.size(), 2u) << p.message;
  EXPECT_TRUE(is_done(PlanStep::Segments));
  EXPECT_EQ(og::app::suggested_plan_step(done()), PlanStep::Moves);
  c.apply(act::SelectSegment{0}, ctx);
  c.apply(act::Nudge{2, 1.0f}, ctx);
  EXPECT_TRUE(is_done(PlanStep::Moves));
  EXPECT_TRUE(is_done(PlanStep::Check)) << "no collision in the planned positions";
  EXPECT_EQ(og::app::suggested_plan_step(done()), PlanStep::Export);

  f = p;
  f.export_dir = dir.file("export");
  c.apply(act::SetFields{f}, ctx);
  c.apply(act::ExportCase{}, ctx);
  EXPECT_NE(p.message.find("Exported the case to"), std::string::npos) << p.message;
  for (const char* file : {"case.json", "navigation-plan.json", "case.glb", "landmarks-initial.mrk.json", "landmarks-planned.mrk.json", "landmarks.csv", "landmark-movements.csv", "plan.ogplan"})
    EXPECT_TRUE(fs::exists(dir.file(std::string("export/") + file))) << file;
  EXPECT_FALSE(fs::is_empty(dir.file("export/segments")));
  EXPECT_FALSE(fs::is_empty(dir.file("export/transforms")));
  // The exported plan names its CT and replays alone to the same segments.
  const auto ops = og::plan::parse_script(og::read_whole_file(dir.file("export/plan.ogplan")));
  ASSERT_TRUE(std::holds_alternative<og::plan::OpLoad>(ops.front().op));
  og::plan::ReplayOptions opt;
  opt.surfaces = false;
  EXPECT_EQ(og::plan::replay(ops, opt).segments.size(), p.result->segments.size());
  EXPECT_TRUE(is_done(PlanStep::Export));
  c.apply(act::Nudge{2, 1.0f}, ctx);
  EXPECT_FALSE(is_done(PlanStep::Export)) << "a change after the export is not exported";
  for (int i = 0; i < og::app::kPlanStepCount; ++i) EXPECT_STRNE(og::app::plan_step_name(PlanStep(i)), "");
}

}  // namespace
