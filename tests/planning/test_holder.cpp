// holder.h: the parts of a thresholded CT that are no anatomy, on synthetic volumes whose parts
// are known by construction, and the `holder remove` plan operation.
#include <gtest/gtest.h>

#include <cmath>

#include "../engine/test_support.h"
#include "planning/holder.h"
#include "planning/plan_replay.h"
#include "planning/plan_script.h"

namespace og::plan {
namespace {

using V3 = Eigen::Vector3d;

// 1 mm voxels, 60 x 60 x 40 of air, and a "skull": a ball of r 14 mm at (30, 30, 20), 600 HU marrow
// in a 1600 HU shell over r > 11. Each test adds boxes of other values (plates, pieces).
struct Scene {
  std::shared_ptr<Volume> ct;
  explicit Scene() {
    ct = std::make_shared<Volume>(test::make_volume({60, 60, 40}, V3(1, 1, 1), [](const V3& p) {
      const double r = (p - V3(30, 30, 20)).norm();
      return r > 14 ? -1000.0 : (r > 11 ? 1600.0 : 600.0);
    }));
  }
  // A box of voxels (inclusive index ranges) set to hu.
  void box(std::array<int, 3> lo, std::array<int, 3> hi, int16_t hu) {
    for (int k = lo[2]; k <= hi[2]; ++k)
      for (int j = lo[1]; j <= hi[1]; ++j)
        for (int i = lo[0]; i <= hi[0]; ++i) ct->voxels[ct->index(i, j, k)] = hu;
  }
  LabelVolume bone() const { return bone_mask(*ct, 226, 3071); }
};

TEST(Holder, APlasticPlateRunningOffTheScanIsFoundAndNothingElse) {
  Scene s;
  s.box({0, 5, 5}, {2, 54, 34}, 450);      // plastic plate at the x = 0 face: 3 x 50 x 30 = 4500 mm3
  s.box({56, 10, 10}, {58, 49, 29}, 450);  // the same plastic, not reaching the edge (x <= 58 of 59)
  s.box({5, 0, 2}, {12, 2, 12}, 1400);     // dense (bone-like) part at the y = 0 face: 8 x 3 x 11
  s.box({50, 57, 2}, {53, 59, 5}, 450);    // small plastic piece at the edge: 4 x 3 x 4 = 48 mm3
  const LabelVolume bone = s.bone();
  const auto found = find_holder_parts(bone, *s.ct);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].voxels, 4500u);
  EXPECT_NEAR(found[0].volume_mm3, 4500.0, 1e-9);
  EXPECT_TRUE(found[0].at_scan_edge);
  EXPECT_FALSE(found[0].largest);
  EXPECT_FLOAT_EQ(found[0].dense_hu, 450.0f);
  EXPECT_TRUE(found[0].centroid_mm.isApprox(V3(1, 29.5, 19.5), 1e-12));
  EXPECT_TRUE(found[0].box_mm.min().isApprox(V3(0, 5, 5)) && found[0].box_mm.max().isApprox(V3(2, 54, 34)));
  EXPECT_NE(describe(found[0]).find("4.5 cm3 at (1.0, 29.5, 19.5) mm, densest 1% 450 HU, at the scan's edge"), std::string::npos)
      << describe(found[0]);

  // A part whose densest 1 % reaches the limit is bone: 60 of the plate's 4500 voxels at 1200 HU.
  Scene d;
  d.box({0, 5, 5}, {2, 54, 34}, 450);
  d.box({0, 5, 5}, {2, 24, 5}, 1200);
  EXPECT_TRUE(find_holder_parts(d.bone(), *d.ct).empty());
  // ... 40 of them (under 1 %) do not make it bone.
  Scene e;
  e.box({0, 5, 5}, {2, 54, 34}, 450);
  e.box({0, 5, 5}, {1, 24, 5}, 1200);
  EXPECT_EQ(find_holder_parts(e.bone(), *e.ct).size(), 1u);

  // The largest part is never a holder, even when it is plastic at the edge.
  Scene only;
  only.ct->voxels.assign(only.ct->voxel_count(), -1000);
  only.box({0, 0, 0}, {20, 20, 20}, 450);
  EXPECT_TRUE(find_holder_parts(only.bone(), *only.ct).empty());
}

TEST(Holder, RemovingClearsExactlyTheHolderAndAPartByAPoint) {
  Scene s;
  s.box({0, 5, 5}, {2, 54, 34}, 450);
  s.box({56, 10, 10}, {58, 49, 29}, 450);
  LabelVolume bone = s.bone();
  const size_t before = bone.count(1);
  const auto gone = remove_holder_parts(bone, *s.ct);
  ASSERT_EQ(gone.size(), 1u);
  EXPECT_EQ(bone.count(1), before - 4500);
  for (int k = 5; k <= 34; ++k) EXPECT_EQ(bone.at(1, 30, k), 0);
  EXPECT_EQ(bone.at(57, 30, 20), 1);  // the other plate stays
  // By a point: the inner plate, 1 mm off its face.
  const BonePart p = remove_part_at(bone, *s.ct, V3(59.5, 30, 20));
  EXPECT_EQ(p.voxels, 3u * 40u * 20u);
  EXPECT_FLOAT_EQ(p.dense_hu, 450.0f);
  EXPECT_EQ(bone.at(57, 30, 20), 0);
  EXPECT_EQ(bone.at(30, 30, 20), 1);  // the ball stays
  // The skull cannot go, nor empty air.
  try {
    remove_part_at(bone, *s.ct, V3(30, 30, 20));
    ADD_FAILURE() << "removed the largest part";
  } catch (const ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("largest part"), std::string::npos) << e.what();
  }
  try {
    remove_part_at(bone, *s.ct, V3(5, 55, 3));
    ADD_FAILURE() << "removed air";
  } catch (const ArgumentError& e) {
    EXPECT_NE(std::string(e.what()).find("no bone within 2 mm of (5.0, 55.0, 3.0) mm"), std::string::npos) << e.what();
  }
  EXPECT_THROW(remove_part_at(bone, *s.ct, V3(NAN, 0, 0)), ArgumentError);
  HolderRule bad;
  bad.densest_fraction = 1.5;
  EXPECT_THROW(find_holder_parts(bone, *s.ct, bad), ArgumentError);
}

TEST(Holder, ThePlanOperationLeavesTheHolderOutBeforeOrAfterTheSplit) {
  Scene s;
  s.box({0, 5, 5}, {2, 54, 34}, 450);
  ReplayOptions opt;
  opt.volume = s.ct;
  opt.collisions = false;
  opt.surfaces = false;
  // Without it, the plate is a segment.
  EXPECT_EQ(replay(parse_script("threshold 226\nsplit\n"), opt).segments.size(), 2u);
  const CaseResult r = replay(parse_script("threshold 226\nholder remove\nsplit\nname skull largest\n"), opt);
  ASSERT_EQ(r.segments.size(), 1u);
  EXPECT_EQ(r.segments[0].name, "skull");
  ASSERT_EQ(r.holder_found.size(), 1u);
  ASSERT_EQ(r.left_out.size(), 1u);
  EXPECT_EQ(r.left_out[0].voxels, 4500u);
  bool said = false;
  for (const auto& line : r.report) said |= line.find("holder remove: 1 part left out of the bone: 4.5 cm3") != std::string::npos;
  EXPECT_TRUE(said);
  // By a point, and the canonical text of both forms.
  EXPECT_EQ(replay(parse_script("threshold 226\nholder remove at 1 30 20\nsplit\n"), opt).segments.size(), 1u);
  for (const char* line : {"holder remove", "holder remove at 1 30 20"}) EXPECT_EQ(to_text(parse_script(line)[0].op), line);
  // After a split (as the window adds it to a plan already split), the holder's segment goes with
  // it; the others keep their names.
  const CaseResult after = replay(parse_script("threshold 226\nsplit\nname skull largest\nholder remove\n"), opt);
  ASSERT_EQ(after.segments.size(), 1u);
  EXPECT_EQ(after.segments[0].name, "skull");
  EXPECT_NE(after.report.back().find("(segments segment-2 with them)"), std::string::npos) << after.report.back();
  // Bad forms say what is wrong.
  EXPECT_THROW(parse_script("holder"), ScriptError);
  EXPECT_THROW(parse_script("holder keep"), ScriptError);
  EXPECT_THROW(parse_script("holder remove at 1 2"), ScriptError);
  try {
    replay(parse_script("threshold 226\nholder remove at 30 30 20\n"), opt);
    ADD_FAILURE();
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("largest part"), std::string::npos) << e.what();
  }
  // Nothing to remove is said, not an error.
  Scene clean;
  const CaseResult c = replay(parse_script("threshold 226\nholder remove\nsplit\n"), [&] {
    ReplayOptions o = opt;
    o.volume = clean.ct;
    return o;
  }());
  EXPECT_TRUE(c.left_out.empty());
  EXPECT_NE(c.report[1].find("nothing removed"), std::string::npos) << c.report[1];
}

}  // namespace
}  // namespace og::plan
