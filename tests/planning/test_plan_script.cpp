#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "engine/mesh_ops.h"
#include "planning/plan_replay.h"
#include "planning/plan_script.h"
#include "plan_test_support.h"

using namespace og::plan;

namespace {

const char* kScript = R"(# a plan
load "some folder/ct.inv3"
threshold 226 3071 resample 0.5
landmark U1 126.3 -206.7 0.5   # upper incisor edge
landmark "free name" 1 2 3
cut plane lefort point 0 0 25 normal 0 0.1 1 radius 40 kerf 1.2
cut plane side point 0 0 25 normal 1 0 0 polygon 0 -10 0 0 10 0 0 10 30 kerf 1
cut curve ptm points 1 2 3 4 5 6 7 8 9 direction 0 0 -1 depth 12 closed
split min-fragment 25 drop
name maxilla at-landmark U1
name skull largest
name piece at 1 2 3
import guide "guide.stl"
join maxilla at-landmark U1
)";

std::string error_of(const std::string& text) { return og::plan::test::script_error_of(text); }

}  // namespace

TEST(PlanScript, ParsesEveryCommand) {
  const auto ops = parse_script(kScript);
  ASSERT_EQ(ops.size(), 13u);
  EXPECT_EQ(std::get<OpLoad>(ops[0].op).path, "some folder/ct.inv3");
  EXPECT_EQ(ops[0].line, 2);
  const auto& t = std::get<OpThreshold>(ops[1].op);
  EXPECT_EQ(t.lo_hu, 226.0f);
  EXPECT_EQ(t.resample_mm, 0.5);
  EXPECT_EQ(std::get<OpLandmark>(ops[3].op).name, "free name");
  const auto& p = std::get<OpCutPlane>(ops[4].op);
  EXPECT_EQ(p.radius_mm, 40.0);
  EXPECT_EQ(p.kerf_mm, 1.2);
  EXPECT_EQ(std::get<OpCutPlane>(ops[5].op).polygon_mm.size(), 3u);
  const auto& c = std::get<OpCutCurve>(ops[6].op);
  EXPECT_EQ(c.points_mm.size(), 3u);
  EXPECT_TRUE(c.closed);
  EXPECT_EQ(c.kerf_mm, 1.0);
  EXPECT_FALSE(std::get<OpSplit>(ops[7].op).merge);
  EXPECT_EQ(std::get<OpName>(ops[8].op).by, OpName::By::Landmark);
  EXPECT_EQ(std::get<OpName>(ops[9].op).by, OpName::By::Largest);
  EXPECT_EQ(std::get<OpImport>(ops[11].op).path, "guide.stl");
  EXPECT_EQ(std::get<OpJoin>(ops[12].op).landmark, "U1");
}

TEST(PlanScript, CanonicalTextParsesBackToTheSameOperations) {
  const auto ops = parse_script(kScript);
  const auto again = parse_script(to_script(ops));
  ASSERT_EQ(again.size(), ops.size());
  for (size_t i = 0; i < ops.size(); ++i) EXPECT_EQ(to_text(again[i].op), to_text(ops[i].op)) << i;
  // Numbers survive exactly.
  EXPECT_EQ(std::get<OpLandmark>(again[2].op).p_mm, std::get<OpLandmark>(ops[2].op).p_mm);
}

TEST(PlanScript, ErrorsNameTheLineAndTheProblem) {
  EXPECT_EQ(error_of("threshold 226\nfrobnicate 1\n"), "line 2: unknown command 'frobnicate'");
  EXPECT_EQ(error_of("\n\nthreshold abc"), "line 3: lower threshold (HU) must be a number, got 'abc'");
  EXPECT_NE(error_of("cut plane a point 0 0 0 normal 0 0 1").find("needs a bound"), std::string::npos);
  EXPECT_NE(error_of("cut plane a point 0 0 0 normal 0 0 0 radius 3").find("normal is zero"), std::string::npos);
  EXPECT_NE(error_of("cut plane a point 0 0 0 normal 0 0 1 radius -3").find("must be positive"), std::string::npos);
  EXPECT_NE(error_of("cut plane a point 0 0 0 normal 0 0 1 polygon 0 0 0 1 1 1").find("at least 3"), std::string::npos);
  EXPECT_NE(error_of("cut curve c points 0 0 0 direction 0 0 1 depth 3").find("at least 2"), std::string::npos);
  EXPECT_NE(error_of("threshold 500 200").find("below the lower"), std::string::npos);
  EXPECT_NE(error_of("landmark N 1 2").find("missing"), std::string::npos);
  EXPECT_NE(error_of("landmark N 1 2 3 4").find("unexpected '4'"), std::string::npos);
  EXPECT_NE(error_of("name x somewhere").find("at x y z"), std::string::npos);
  EXPECT_NE(error_of("load \"unterminated").find("unterminated quote"), std::string::npos);
  EXPECT_NE(error_of("threshold 1e999").find("must be a number"), std::string::npos);
}

namespace {
// A 40 x 20 x 20 mm box of "bone" (1000 HU) in air, 1 mm voxels.
std::shared_ptr<const og::Volume> box_ct() {
  auto v = std::make_shared<og::Volume>();
  v->dims = {50, 30, 30};
  v->voxels.assign(v->voxel_count(), int16_t(-1000));
  for (int k = 5; k < 25; ++k)
    for (int j = 5; j < 25; ++j)
      for (int i = 5; i < 45; ++i) v->voxels[v->index(i, j, k)] = 1000;
  return v;
}
}  // namespace

TEST(PlanReplay, APlaneCutThroughABoxGivesTwoNamedWatertightSegments) {
  const auto ops = parse_script(R"(
threshold 500
landmark L 10 15 15
landmark R 40 15 15
cut plane middle point 25.3 15 15 normal 1 0 0 radius 30 kerf 1
split min-fragment 1
name left at-landmark L
name right at 40 15 15
)");
  ReplayOptions opt;
  opt.volume = box_ct();
  const CaseResult r = replay(ops, opt);
  ASSERT_EQ(r.segments.size(), 2u);
  double total = 0;
  for (const auto& s : r.segments) {
    ASSERT_NE(s.mesh, nullptr);
    EXPECT_TRUE(og::mesh_topology(*s.mesh).watertight()) << s.name;
    total += s.volume_mm3;
  }
  // 40x20x20 voxels of bone, less the one voxel layer (x = 25) the 1 mm kerf centred at 25.3 takes.
  EXPECT_DOUBLE_EQ(total, 40.0 * 20 * 20 - 20.0 * 20);
  EXPECT_EQ(r.landmarks.find("L")->segment, "left");
  EXPECT_EQ(r.landmarks.find("R")->segment, "right");
  const auto& left = r.segments[0].name == "left" ? r.segments[0] : r.segments[1];
  EXPECT_DOUBLE_EQ(left.volume_mm3, 20.0 * 20 * 20);  // x = 5..24
}

TEST(PlanReplay, JoinMakesAPieceOnePartOfANamedSegment) {
  const auto ops = parse_script(R"(
threshold 500
cut plane a point 20.3 15 15 normal 1 0 0 radius 30
cut plane b point 30.3 15 15 normal 1 0 0 radius 30
split min-fragment 1
name left at 10 15 15
join left at 25 15 15
)");
  ReplayOptions opt;
  opt.volume = box_ct();
  const CaseResult r = replay(ops, opt);
  ASSERT_EQ(r.segments.size(), 2u);
  const auto& left = r.segments[0].name == "left" ? r.segments[0] : r.segments[1];
  // x = 5..19 and 21..29: 24 voxel layers of 20 x 20.
  EXPECT_DOUBLE_EQ(left.volume_mm3, 24.0 * 20 * 20);
  EXPECT_TRUE(og::mesh_topology(*left.mesh).watertight());
  EXPECT_EQ(og::mesh_topology(*left.mesh).components, 2u) << "two pieces, one segment";
}

TEST(PlanReplay, SameScriptTwiceGivesIdenticalCaseFiles) {
  const auto ops = parse_script("threshold 500\ncut plane c point 20 15 15 normal 1 0.2 0 radius 40\nsplit\nname a largest\n");
  ReplayOptions opt;
  opt.volume = box_ct();
  const auto dir = std::filesystem::path(::testing::TempDir()) / "og_replay";
  std::string first, second;
  for (std::string* out : {&first, &second}) {
    std::filesystem::remove_all(dir);
    write_case(replay(ops, opt), dir.string());
    std::ifstream c(dir / "case.json"), m(dir / "segments" / "a.stl", std::ios::binary);
    *out = std::string(std::istreambuf_iterator<char>(c), {}) + std::string(std::istreambuf_iterator<char>(m), {});
  }
  EXPECT_FALSE(first.empty());
  EXPECT_EQ(first, second);
}

TEST(PlanReplay, OperationsOutOfOrderFailNamingTheirLine) {
  ReplayOptions opt;
  opt.volume = box_ct();
  try {
    replay(parse_script("\ncut plane c point 0 0 0 normal 0 0 1 radius 5\n"), opt);
    FAIL() << "no error";
  } catch (const ScriptError& e) {
    EXPECT_EQ(e.line(), 2);
    EXPECT_NE(std::string(e.what()).find("threshold"), std::string::npos);
  }
  try {
    replay(parse_script("threshold 500\nsplit\nname a largest\nname b at 20 15 15\n"), opt);
    FAIL() << "no error";
  } catch (const ScriptError& e) {
    EXPECT_EQ(e.line(), 4);
    EXPECT_NE(std::string(e.what()).find("already named 'a'"), std::string::npos) << e.what();
  }
  try {
    replay(parse_script("threshold 500\nsplit\nname x at 0 0 0\n"), opt);
    FAIL() << "no error";
  } catch (const ScriptError& e) {
    EXPECT_EQ(e.line(), 3);
    EXPECT_NE(std::string(e.what()).find("no bone segment"), std::string::npos);
  }
}

TEST(PlanScript, LandmarkEditColorAndImportLinesRoundTrip) {
  const auto ops = parse_script(
      "landmark-remove \"free name\"\nlandmark-rename U1 U1b\ncolor maxilla 0.25 0.5 1\nlandmarks-import \"my dir/pts.mrk.json\"\n");
  ASSERT_EQ(ops.size(), 4u);
  EXPECT_EQ(std::get<OpLandmarkRemove>(ops[0].op).name, "free name");
  EXPECT_EQ(std::get<OpLandmarkRename>(ops[1].op).old_name, "U1");
  EXPECT_EQ(std::get<OpLandmarkRename>(ops[1].op).new_name, "U1b");
  EXPECT_EQ(std::get<OpColor>(ops[2].op).segment, "maxilla");
  EXPECT_EQ(std::get<OpColor>(ops[2].op).rgb, Eigen::Vector3d(0.25, 0.5, 1));
  EXPECT_EQ(std::get<OpLandmarksImport>(ops[3].op).path, "my dir/pts.mrk.json");
  EXPECT_EQ(to_text(ops[0].op), "landmark-remove \"free name\"");
  EXPECT_EQ(to_text(ops[1].op), "landmark-rename U1 U1b");
  EXPECT_EQ(to_text(ops[2].op), "color maxilla 0.25 0.5 1");
  EXPECT_EQ(to_text(ops[3].op), "landmarks-import \"my dir/pts.mrk.json\"");
  const auto again = parse_script(to_script(ops));
  ASSERT_EQ(again.size(), ops.size());
  for (size_t i = 0; i < ops.size(); ++i) EXPECT_EQ(to_text(again[i].op), to_text(ops[i].op)) << i;
  EXPECT_NE(error_of("landmark-rename U1").find("missing new landmark name"), std::string::npos);
  EXPECT_NE(error_of("landmark-remove").find("missing landmark name"), std::string::npos);
  EXPECT_EQ(error_of("\ncolor a 0 1.5 0"), "line 2: green (0..1) must be between 0 and 1, got 1.5");
  EXPECT_NE(error_of("color a 0 -0.1 0").find("between 0 and 1"), std::string::npos);
  EXPECT_NE(error_of("color a 0 0").find("missing blue"), std::string::npos);
  EXPECT_NE(error_of("landmarks-import").find("missing landmark file"), std::string::npos);
}

TEST(PlanReplay, LandmarksAreRemovedRenamedAndImported) {
  const auto dir = std::filesystem::path(::testing::TempDir()) / "og_lm_import";
  std::filesystem::create_directories(dir);
  {
    std::ofstream f(dir / "pts.csv");
    f << "name,x,y,z\nA,1,2,3\nNew,4,5,6\n";
  }
  ReplayOptions opt;
  opt.volume = box_ct();
  opt.base_dir = dir.string();
  const CaseResult r = replay(parse_script("landmark A 10 10 10\nlandmark B 11 11 11\nlandmark C 12 12 12\n"
                                           "landmark-remove B\nlandmark-rename C Cx\nlandmarks-import pts.csv\n"),
                              opt);
  ASSERT_EQ(r.landmarks.size(), 3u);
  EXPECT_EQ(r.landmarks.list()[0].name, "A");
  EXPECT_EQ(r.landmarks.list()[0].p_ct_mm, Eigen::Vector3d(1, 2, 3)) << "moved by the import";
  EXPECT_EQ(r.landmarks.list()[1].name, "Cx");
  EXPECT_EQ(r.landmarks.list()[1].p_ct_mm, Eigen::Vector3d(12, 12, 12));
  EXPECT_EQ(r.landmarks.list()[2].name, "New");
  EXPECT_EQ(r.landmarks.find("B"), nullptr);

  const auto fails = [&](const std::string& script, int line, const std::string& part) {
    try {
      replay(parse_script(script), opt);
      ADD_FAILURE() << "no error for " << script;
    } catch (const ScriptError& e) {
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  fails("landmark A 1 1 1\nlandmark-remove Z\n", 2, "no landmark 'Z'");
  fails("landmark A 1 1 1\nlandmark-rename Z Y\n", 2, "no landmark 'Z'");
  fails("landmark A 1 1 1\nlandmark B 2 2 2\nlandmark-rename A B\n", 3, "'B'");
  fails("landmark A 1 1 1\nlandmark-rename A \"bad,name\"\n", 2, "bad,name");
  fails("\nlandmarks-import missing.csv\n", 2, "missing.csv");
  fails("landmarks-import pts.txt\n", 1, "pts.txt");
}

TEST(PlanReplay, ColorSetsTheNamedSegmentsColour) {
  ReplayOptions opt;
  opt.volume = box_ct();
  opt.surfaces = false;
  const CaseResult r = replay(parse_script("threshold 500\nsplit\nname box largest\ncolor box 0.1 0.2 0.3\n"), opt);
  ASSERT_EQ(r.segments.size(), 1u);
  EXPECT_EQ(r.segments[0].color, Eigen::Vector3f(0.1f, 0.2f, 0.3f));
  try {
    replay(parse_script("threshold 500\nsplit\ncolor nothing 0 0 0\n"), opt);
    FAIL() << "no error";
  } catch (const ScriptError& e) {
    EXPECT_EQ(e.line(), 3);
    EXPECT_NE(std::string(e.what()).find("no segment named 'nothing'"), std::string::npos) << e.what();
  }
}
