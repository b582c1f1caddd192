// Osteotomy templates (planning/templates.h): expansion into ordinary cuts, the `template` script
// command, and their effect on a synthetic jaw and on the sample CT.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <numbers>

#include "engine/error.h"
#include "engine/mesh_ops.h"
#include "engine/paths.h"
#include "engine/volume_io.h"
#include "planning/plan_replay.h"
#include "planning/plan_script.h"
#include "planning/templates.h"

using namespace og::plan;
using Eigen::Vector3d;

namespace {

// ---- a synthetic jaw ---------------------------------------------------------------------------
// 1 mm voxels, origin 0, identity direction: voxel (i, j, k) sits at (i, j, k) mm (LPS: +x patient
// left, +y posterior, +z superior). Bone is 1000 HU, air -1000.
//  * skull: a block x 10..110, y 10..110, z 70..99;
//  * the dental arch, a U in the axial plane: centre line a half circle of radius 25 about
//    (60, 45) in front (y < 45) and two straight arms x = 35 and x = 85 behind, band +-4 mm;
//  * upper arch (maxilla with its teeth): on the arch for y <= 60, z 50..69, hanging from the skull;
//  * lower teeth: on the arch for y <= 60, z 42..49, touching the upper row (occlusal contact
//    between z 49 and 50);
//  * mandibular body: on the arch for y <= 90, z 25..41;
//  * rami: on the arms, y 75..90, z 25..59; condylar processes y 80..86, z 60..69, touching the
//    skull at z 70.
constexpr int kN[3] = {121, 121, 111};

bool on_arch(double x, double y) {
  if (y < 45) return std::abs(std::hypot(x - 60, y - 45) - 25) <= 4;
  return std::abs(x - 35) <= 4 || std::abs(x - 85) <= 4;
}

bool bone(int x, int y, int z) {
  if (x >= 10 && x <= 110 && y >= 10 && y <= 110 && z >= 70 && z <= 99) return true;  // skull
  if (!on_arch(x, y)) return false;
  const bool arm = y >= 45;
  if (z >= 42 && z <= 69 && y <= 60) return true;   // teeth rows and maxilla
  if (z >= 25 && z <= 41 && y <= 90) return true;   // mandibular body
  if (arm && y >= 75 && y <= 90 && z >= 25 && z <= 59) return true;  // ramus
  if (arm && y >= 80 && y <= 86 && z >= 60 && z <= 69) return true;  // condylar process
  return false;
}

std::shared_ptr<const og::Volume> jaw_ct() {
  auto v = std::make_shared<og::Volume>();
  v->dims = {kN[0], kN[1], kN[2]};
  v->voxels.assign(v->voxel_count(), int16_t(-1000));
  for (int k = 0; k < kN[2]; ++k)
    for (int j = 0; j < kN[1]; ++j)
      for (int i = 0; i < kN[0]; ++i)
        if (bone(i, j, k)) v->voxels[v->index(i, j, k)] = 1000;
  return v;
}

// The standard landmarks, placed on the synthetic jaw analytically (inside bone voxels).
const char* kJawLandmarks = R"(
threshold 226
landmark N 60 12 90
landmark U1 60 20 51
landmark U6-L 88 50 51
landmark U6-R 32 50 51
landmark L1 60 20 48
landmark L6-L 88 50 48
landmark L6-R 32 50 48
landmark B 60 17 38
landmark Pog 60 17 32
landmark Me 60 20 25
landmark Go-L 88 88 26
landmark Go-R 32 88 26
)";

// Ordinary bounded cut planes through each condylar neck.
const char* kCondyleCuts = R"(
cut plane condyle-L point 85 83 64.5 normal 0 0 1 radius 8
cut plane condyle-R point 35 83 64.5 normal 0 0 1 radius 8
)";

LandmarkSet jaw_landmarks() {
  LandmarkSet s;
  for (const auto& op : parse_script(kJawLandmarks))
    if (const auto* l = std::get_if<OpLandmark>(&op.op)) s.add(l->name, l->p_mm);
  return s;
}

std::map<std::string, std::string> segment_of(const CaseResult& r) {
  std::map<std::string, std::string> on;
  for (const auto& l : r.landmarks.list()) on[l.name] = l.segment;
  return on;
}

std::string argument_error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const og::ArgumentError& e) {
    return e.what();
  }
  return "";
}

CaseResult replay_jaw(const std::string& script) {
  ReplayOptions opt;
  static const std::shared_ptr<const og::Volume> ct = jaw_ct();
  opt.volume = ct;
  opt.surfaces = false;
  return replay(parse_script(script), opt);
}

}  // namespace

// ---- expansion --------------------------------------------------------------------------------

TEST(Templates, ExpandIntoOrdinaryCutsThatRoundTripAsText) {
  const LandmarkSet lm = jaw_landmarks();
  for (const auto& ops : {lefort1_template(lm), mandible_separation_template(lm), sagittal_split_template(lm, 'L'),
                          sagittal_split_template(lm, 'R')}) {
    ASSERT_FALSE(ops.empty());
    for (const Op& op : ops) {
      EXPECT_TRUE(std::holds_alternative<OpCutPlane>(op) || std::holds_alternative<OpCutCurve>(op));
      // The expanded text is a script line that gives the same cut back, exactly.
      const std::string text = to_text(op);
      const auto again = parse_line(text, 1);
      ASSERT_TRUE(again.has_value()) << text;
      EXPECT_EQ(to_text(again->op), text);
    }
  }
}

TEST(Templates, MandibleSeparationLiesBetweenTheOcclusalPlanes) {
  const auto ops = mandible_separation_template(jaw_landmarks(), 1.0);
  ASSERT_EQ(ops.size(), 1u);
  const auto& c = std::get<OpCutPlane>(ops[0]);
  EXPECT_NEAR(c.point_mm.z(), 49.5, 1e-9);
  EXPECT_NEAR(std::abs(c.normal.z()), 1.0, 1e-9);
  ASSERT_EQ(c.polygon_mm.size(), 4u);
  for (const auto& p : c.polygon_mm) {
    EXPECT_NEAR(p.z(), 49.5, 1e-9);
    // In front of the rami (y >= 75), laterally just beyond the molars.
    EXPECT_LE(p.y(), 62.0 + 1e-9);
    EXPECT_GE(p.y(), 10.0 - 1e-9);
    EXPECT_GE(p.x(), 26.0 - 1e-9);
    EXPECT_LE(p.x(), 94.0 + 1e-9);
  }
}

TEST(Templates, SagittalSplitIsABuccalCurveSweptMedially) {
  const auto ops = sagittal_split_template(jaw_landmarks(), 'L', 1.0, 8.0);
  ASSERT_EQ(ops.size(), 1u);
  const auto& c = std::get<OpCutCurve>(ops[0]);
  EXPECT_EQ(c.name, "sagittal-split-L");
  ASSERT_EQ(c.points_mm.size(), 3u);
  for (const auto& p : c.points_mm) EXPECT_DOUBLE_EQ(p.x(), 91.0);  // 3 mm lateral of L6-L / Go-L
  EXPECT_EQ(c.direction, Vector3d(-1, 0, 0));                       // medially, for the left side
  EXPECT_DOUBLE_EQ(c.depth_mm, 11.0);
  // Behind the last molar and above the occlusal plane, down the ridge, to below the lower border.
  EXPECT_EQ(c.points_mm[0], Vector3d(91, 75, 56));
  EXPECT_EQ(c.points_mm[1], Vector3d(91, 62, 42));
  EXPECT_EQ(c.points_mm[2], Vector3d(91, 62, 18));  // Me.z - 3 = 22 is above Go.z - 8
  const auto r = std::get<OpCutCurve>(sagittal_split_template(jaw_landmarks(), 'R')[0]);
  EXPECT_EQ(r.direction, Vector3d(1, 0, 0));
  EXPECT_DOUBLE_EQ(r.points_mm[0].x(), 29.0);
}

TEST(Templates, MissingLandmarksAreNamed) {
  LandmarkSet lm;
  lm.add("U1", {0, 0, 0});
  EXPECT_EQ(argument_error_of([&] { lefort1_template(lm); }),
            "lefort1 template needs landmarks U1, U6-L, U6-R (missing: U6-L, U6-R)");
  EXPECT_EQ(argument_error_of([&] { mandible_separation_template(lm); }),
            "mandible-separation template needs landmarks U1, L1 (missing: L1)");
  EXPECT_EQ(argument_error_of([&] { sagittal_split_template(lm, 'R'); }),
            "sagittal-split-R template needs landmarks Go-R, L6-R (missing: Go-R, L6-R)");
  EXPECT_NE(argument_error_of([&] { sagittal_split_template(lm, 'X'); }).find("'L' or 'R'"), std::string::npos);
  LandmarkSet full = jaw_landmarks();
  EXPECT_NE(argument_error_of([&] { lefort1_template(full, -3); }).find("height"), std::string::npos);
  EXPECT_NE(argument_error_of([&] { mandible_separation_template(full, 0); }).find("kerf"), std::string::npos);
  // Sides swapped: L6-L on the right of B.
  full.move("L6-L", {20, 50, 48});
  EXPECT_NE(argument_error_of([&] { sagittal_split_template(full, 'L'); }).find("left of B"), std::string::npos);
  // Mandible separation without molars: still a bounded plane through the incisors.
  LandmarkSet inc;
  inc.add("U1", {60, 20, 51});
  inc.add("L1", {60, 20, 48});
  const auto c = std::get<OpCutPlane>(mandible_separation_template(inc)[0]);
  EXPECT_NEAR(c.point_mm.z(), 49.5, 1e-9);
  EXPECT_EQ(c.polygon_mm.size(), 4u);
}

// ---- the script command ------------------------------------------------------------------------

TEST(Templates, ScriptCommandParsesAndRoundTrips) {
  const auto ops = parse_script(
      "template lefort1\ntemplate lefort1 height 25 kerf 1.5\ntemplate mandible-separation kerf 2\n"
      "template sagittal-split-L depth 10\ntemplate sagittal-split-R\n");
  ASSERT_EQ(ops.size(), 5u);
  const auto& t1 = std::get<OpTemplate>(ops[1].op);
  EXPECT_EQ(t1.kind, OpTemplate::Kind::LeFort1);
  EXPECT_EQ(t1.height_mm, 25.0);
  EXPECT_EQ(t1.kerf_mm, 1.5);
  EXPECT_FALSE(std::get<OpTemplate>(ops[0].op).height_mm.has_value());
  EXPECT_EQ(std::get<OpTemplate>(ops[3].op).kind, OpTemplate::Kind::SagittalSplitL);
  EXPECT_EQ(std::get<OpTemplate>(ops[3].op).depth_mm, 10.0);
  EXPECT_EQ(std::get<OpTemplate>(ops[4].op).kind, OpTemplate::Kind::SagittalSplitR);
  const char* texts[] = {"template lefort1", "template lefort1 height 25 kerf 1.5", "template mandible-separation kerf 2",
                         "template sagittal-split-L depth 10", "template sagittal-split-R"};
  for (size_t i = 0; i < ops.size(); ++i) EXPECT_EQ(to_text(ops[i].op), texts[i]);
  const auto again = parse_script(to_script(ops));
  ASSERT_EQ(again.size(), ops.size());
  for (size_t i = 0; i < ops.size(); ++i) EXPECT_EQ(to_text(again[i].op), to_text(ops[i].op));

  auto error_of = [](const std::string& text) {
    try {
      parse_script(text);
    } catch (const ScriptError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(error_of("\ntemplate lefort2"),
            "line 2: unknown template 'lefort2' (lefort1, mandible-separation, sagittal-split-L or sagittal-split-R)");
  EXPECT_NE(error_of("template").find("missing template kind"), std::string::npos);
  EXPECT_NE(error_of("template mandible-separation height 3").find("lefort1 template only"), std::string::npos);
  EXPECT_NE(error_of("template lefort1 depth 3").find("sagittal-split templates only"), std::string::npos);
  EXPECT_NE(error_of("template lefort1 height -1").find("must be positive"), std::string::npos);
  EXPECT_NE(error_of("template lefort1 kerf 1 extra").find("unexpected 'extra'"), std::string::npos);
}

TEST(Templates, ReplayNamesMissingLandmarksWithTheLine) {
  try {
    replay_jaw("threshold 226\nlandmark U1 60 20 51\n\ntemplate lefort1\n");
    FAIL() << "no error";
  } catch (const ScriptError& e) {
    EXPECT_EQ(e.line(), 4);
    EXPECT_NE(std::string(e.what()).find("missing: U6-L, U6-R"), std::string::npos) << e.what();
  }
  try {
    replay_jaw("template mandible-separation\n");
    FAIL() << "no error";
  } catch (const ScriptError& e) {
    EXPECT_NE(std::string(e.what()).find("threshold"), std::string::npos) << e.what();
  }
}

// ---- on the synthetic jaw -----------------------------------------------------------------------

TEST(TemplatesJaw, WithoutCutsTheJawIsOneBone) {
  const CaseResult r = replay_jaw(std::string(kJawLandmarks) + "split min-fragment 20\n");
  EXPECT_EQ(r.segments.size(), 1u);
}

TEST(TemplatesJaw, MandibleSeparationAndCondyleCutsFreeTheMandible) {
  const CaseResult r = replay_jaw(std::string(kJawLandmarks) + "template mandible-separation\n" + kCondyleCuts +
                                  "split min-fragment 20\nname skull at-landmark N\nname mandible at-landmark L1\n");
  ASSERT_EQ(r.segments.size(), 2u);
  const auto on = segment_of(r);
  for (const char* n : {"L1", "L6-L", "L6-R", "Go-L", "Go-R", "Pog", "Me", "B"}) EXPECT_EQ(on.at(n), "mandible") << n;
  for (const char* n : {"U1", "U6-L", "U6-R", "N"}) EXPECT_EQ(on.at(n), "skull") << n;
  // The report gives the expanded cut as a script line.
  bool reported = false;
  for (const auto& line : r.report)
    if (line.rfind("template mandible-separation: cut plane mandible-separation point ", 0) == 0) {
      reported = true;
      // ... which, pasted into the script instead of the template, gives the same case.
      const std::string cut = line.substr(line.find(": ") + 2);
      const CaseResult r2 = replay_jaw(std::string(kJawLandmarks) + cut + "\n" + kCondyleCuts +
                                       "split min-fragment 20\nname skull at-landmark N\nname mandible at-landmark L1\n");
      EXPECT_EQ(r2.labels->labels, r.labels->labels);
    }
  EXPECT_TRUE(reported);
  // Without the condyle cuts the mandible still hangs from the skull.
  const CaseResult no_condyles = replay_jaw(std::string(kJawLandmarks) + "template mandible-separation\nsplit min-fragment 20\n");
  EXPECT_EQ(no_condyles.segments.size(), 1u);
}

TEST(TemplatesJaw, BilateralSagittalSplitGivesDistalAndTwoProximalSegments) {
  const CaseResult r = replay_jaw(std::string(kJawLandmarks) + "template mandible-separation\n" + kCondyleCuts +
                                  "template sagittal-split-L\ntemplate sagittal-split-R\nsplit min-fragment 20\n"
                                  "name skull at-landmark N\nname distal at-landmark L1\n"
                                  "name proximal-L at-landmark Go-L\nname proximal-R at-landmark Go-R\n");
  ASSERT_EQ(r.segments.size(), 4u);
  const auto on = segment_of(r);
  for (const char* n : {"L1", "L6-L", "L6-R", "Pog", "Me", "B"}) EXPECT_EQ(on.at(n), "distal") << n;
  EXPECT_EQ(on.at("Go-L"), "proximal-L");
  EXPECT_EQ(on.at("Go-R"), "proximal-R");
  for (const char* n : {"U1", "U6-L", "U6-R", "N"}) EXPECT_EQ(on.at(n), "skull") << n;
  std::map<std::string, double> vol;
  for (const auto& s : r.segments) vol[s.name] = s.volume_mm3;
  EXPECT_NEAR(vol["proximal-L"], vol["proximal-R"], 1e-9);  // the jaw is symmetric
  EXPECT_GT(vol["distal"], vol["proximal-L"]);
}

// ---- on the sample CT ------------------------------------------------------------------------------

// A script replayed on the sample CT at `path`, without surfaces.
CaseResult replay_on_sample(const std::string& script, const std::string& path) {
  ReplayOptions opt;
  opt.volume = std::make_shared<const og::Volume>(og::read_inv3(path));
  opt.surfaces = false;
  return replay(parse_script(script), opt);
}

// U1 and both U6 on the maxilla, N on the skull, the maxilla a plausible volume.
void expect_maxilla_freed(const CaseResult& r) {
  const auto on = segment_of(r);
  EXPECT_EQ(on.at("U1"), "maxilla");
  EXPECT_EQ(on.at("U6-L"), "maxilla");
  EXPECT_EQ(on.at("U6-R"), "maxilla");
  EXPECT_EQ(on.at("N"), "skull");
  for (const auto& s : r.segments)
    if (s.name == "maxilla") {
      EXPECT_GT(s.volume_mm3, 15000.0);
      EXPECT_LT(s.volume_mm3, 60000.0);
    }
}

// The landmarks of assets/plans/lefort1_sample.ogplan (picked on the sample CT), with its threshold.
constexpr const char* kSampleLandmarks = R"(
threshold 226 3071
landmark N 122.5 -201.0 72.0
landmark U1 126.3 -206.7 0.0
landmark U6-R 101.9 -171.2 3.0
landmark U6-L 151.1 -172.0 3.0
)";

TEST(TemplatesSample, LeFortITemplateSeparatesTheMaxillaWithU1) {
  const std::string path = og::sample_case_path();
  if (!std::filesystem::exists(path)) GTEST_FAIL() << "sample case missing at " << path << ": run tools/fetch-sample.sh";
  // The landmarks of assets/plans/lefort1_sample.ogplan, its cuts replaced by the template.
  const std::string script = std::string(kSampleLandmarks) + R"(template lefort1 kerf 1.5
split min-fragment 50 merge
name maxilla at-landmark U1
name skull at-landmark N
join maxilla at-landmark U6-L
join maxilla at-landmark U6-R
)";
  // Close to the hand-placed cuts of that script.
  LandmarkSet lm;
  for (const auto& op : parse_script(script))
    if (const auto* l = std::get_if<OpLandmark>(&op.op)) lm.add(l->name, l->p_mm);
  const auto cuts = lefort1_template(lm, 27, 1.5);
  ASSERT_EQ(cuts.size(), 2u);
  const auto& h = std::get<OpCutPlane>(cuts[0]);
  const auto& p = std::get<OpCutPlane>(cuts[1]);
  EXPECT_GT(h.normal.dot(Vector3d(0, 0, 1)), std::cos(6.0 * std::numbers::pi / 180));  // the occlusal plane tilts ~5 deg
  EXPECT_NEAR(h.point_mm.z(), 27.0, 3.0);
  EXPECT_NEAR(std::abs(p.normal.dot(Vector3d(0, 1, 0))), 1.0, 0.01);
  EXPECT_NEAR(p.point_mm.y(), -134.0, 2.0);
  // The template follows the occlusal plane, which rises 3 mm from U1 to the U6s (about 5 degrees):
  // its posterior corners sit up to about 7 mm above the script's level (z = 27) ones.
  const Vector3d ref_h[8] = {{89, -134, 27}, {164, -134, 27}, {164, -166, 27}, {186, -166, 27},
                             {186, -222, 27}, {64, -222, 27},  {64, -166, 27},  {89, -166, 27}};
  for (const Vector3d& c : h.polygon_mm) {
    double best = 1e9;
    for (const Vector3d& r : ref_h) best = std::min(best, (c - r).norm());
    EXPECT_LT(best, 8.0) << c.transpose();
  }

  expect_maxilla_freed(replay_on_sample(script, path));
}

TEST(TemplatesSample, LeFortITemplateAtItsDefaultKerfFreesTheMaxilla) {
  // The window's template button: `template lefort1` with no kerf (1 mm) on the sample's 1.5 mm
  // slices. Its slabs are one slice step thick along their normals (osteotomy.h), so the cut frees
  // the maxilla as the 1.5 mm script does; a 1 mm slab would leave a bridge (one 593 cm3 segment).
  const std::string path = og::sample_case_path();
  if (!std::filesystem::exists(path)) GTEST_FAIL() << "sample case missing at " << path << ": run tools/fetch-sample.sh";
  const std::string script = std::string(kSampleLandmarks) + R"(template lefort1
split min-fragment 50 merge
name maxilla at-landmark U1
name skull at-landmark N
)";
  const CaseResult r = replay_on_sample(script, path);
  expect_maxilla_freed(r);
  ASSERT_NE(r.find_segment("maxilla"), nullptr);
  // The report says the grid made the horizontal slab thicker than the blade.
  bool said = false;
  for (const auto& line : r.report) said = said || (line.find("lefort1-horizontal") != std::string::npos && line.find("on this CT's grid") != std::string::npos);
  EXPECT_TRUE(said);
}
