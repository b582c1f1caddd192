// The plan history's autosave format (planning/plan_history.h): what it writes reads back as the
// same history; a damaged file is an error naming it; where autosaves go.
#include <gtest/gtest.h>

#include <string>

#include "engine/error.h"
#include "planning/plan_history.h"

namespace {

using og::plan::PlanHistory;

PlanHistory three_ops() {
  PlanHistory h;
  h.ops = og::plan::parse_script("load sample\nlandmark ANS 1 2 3\nlandmark PNS 4 5 6\n");
  h.applied = 2;
  h.base_dir = "/cases/a b";
  return h;
}

TEST(PlanHistory, WhatIsWrittenReadsBackAsTheSameHistory) {
  const PlanHistory h = three_ops();
  const std::string text = og::plan::format_plan_history(h);
  EXPECT_EQ(text.rfind("# OrthoGuide plan autosave 1\n# applied 2\n# base /cases/a b\n", 0), 0u) << text;
  const PlanHistory back = og::plan::parse_plan_history(text, "a.ogplan-autosave");
  EXPECT_EQ(back.applied, 2u);
  EXPECT_EQ(back.base_dir, h.base_dir);
  EXPECT_EQ(og::plan::to_script(back.ops), og::plan::to_script(h.ops));
  // A plan-script reader reads it too: the header lines are comments.
  EXPECT_EQ(og::plan::parse_script(text).size(), 3u);
  // No base folder: no line.
  PlanHistory nb = h;
  nb.base_dir.clear();
  EXPECT_EQ(og::plan::format_plan_history(nb).find("# base"), std::string::npos);
}

TEST(PlanHistory, ADamagedFileIsAnErrorNamingIt) {
  const std::string ops = "load sample\nlandmark ANS 1 2 3\n";
  for (const auto& [text, expect] : std::vector<std::pair<std::string, std::string>>{
           {"", "not an OrthoGuide plan autosave"},
           {"load sample\n", "not an OrthoGuide plan autosave"},
           {"# OrthoGuide plan autosave 1\n" + ops, "no '# applied'"},
           {"# OrthoGuide plan autosave 1\n# applied 3\n" + ops, "'# applied 3' but the history has 2"},
           {"# OrthoGuide plan autosave 1\n# applied x\n" + ops, "with a count"},
           {"# OrthoGuide plan autosave 1\n# applied 1\n# applied 1\n" + ops, "once"},
           {"# OrthoGuide plan autosave 1\n# applied 1\n# base a\n# base b\n" + ops, "twice"},
       }) {
    try {
      og::plan::parse_plan_history(text, "h.ogplan-autosave");
      ADD_FAILURE() << text;
    } catch (const og::IoError& e) {
      EXPECT_NE(std::string(e.what()).find("h.ogplan-autosave: "), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(og::plan::parse_plan_history("# OrthoGuide plan autosave 1\n# applied 0\nbogus op\n", "h"), og::plan::ScriptError);
  PlanHistory bad = three_ops();
  bad.applied = 4;
  EXPECT_THROW(og::plan::format_plan_history(bad), og::ArgumentError);
}

TEST(PlanHistory, FolderAndFileNamesFollowXdgAndTheCase) {
  EXPECT_EQ(og::plan::default_autosave_dir("/x/state", "/home/u"), "/x/state/orthoguide/autosave");
  EXPECT_EQ(og::plan::default_autosave_dir("", "/home/u"), "/home/u/.local/state/orthoguide/autosave");
  EXPECT_EQ(og::plan::default_autosave_dir(nullptr, nullptr), "");
  const std::string a = og::plan::autosave_file("/s", "/cases/a/ct.inv3");
  const std::string b = og::plan::autosave_file("/s", "/cases/b/ct.inv3");
  EXPECT_EQ(a.rfind("/s/ct.inv3-", 0), 0u) << a;
  EXPECT_NE(a, b);  // same file name, other case
  EXPECT_EQ(a, og::plan::autosave_file("/s", "/cases/a/../a/ct.inv3"));
}

}  // namespace
