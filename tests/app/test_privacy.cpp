// Patient identifiers (DICOM PatientName/PatientID, the InVesalius project name) never reach the
// command line's output, the files it writes, or the case line the UI draws, unless asked for.
#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "../engine/test_support.h"
#include "cli_test_support.h"
#include "engine/paths.h"
#include "engine/volume.h"
#include "session.h"

namespace fs = std::filesystem;

namespace {

/// Every file under `dir` that holds one of `ids` (as "file: id").
std::vector<std::string> files_holding(const fs::path& dir, const std::vector<std::string>& ids) {
  std::vector<std::string> hits;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string bytes = og::test::read_bytes(e.path().string());
    for (const auto& id : ids)
      if (bytes.find(id) != std::string::npos) hits.push_back(e.path().string() + ": " + id);
  }
  return hits;
}

std::vector<std::string> texts_holding(const std::string& text, const std::vector<std::string>& ids) {
  std::vector<std::string> hits;
  for (const auto& id : ids)
    if (text.find(id) != std::string::npos) hits.push_back(id);
  return hits;
}

}  // namespace

TEST(Privacy, TheSampleProjectsNameIsAnIdentifierTheReaderKeeps) {
  OG_REQUIRE_SAMPLE(sample);
  // The independent reference: the name as it stands in the project's plist (checked by hand:
  // InVesalius names a project after the patient).
  EXPECT_EQ(og::read_volume(sample).patient_name, "ProMED CT 0051");
}

TEST(Privacy, NoPlanExportOrSurfaceOfTheSampleHoldsItsProjectName) {
  OG_REQUIRE_SAMPLE(sample);
  const std::vector<std::string> ids = {"ProMED CT 0051", "ProMED"};
  og::test::TempFolder dir;
  const std::string script = std::string(OG_SOURCE_DIR) + "/assets/plans/lefort1_sample.ogplan";
  const auto r = og::test::run_cli("plan run " + script + " --volume " + sample + " --out " + dir.file("plan") + " --json");
  ASSERT_EQ(r.code, 0) << r.out;
  const auto s = og::test::run_cli("surface " + sample + " --out " + dir.file("bone.glb") + " --simplify 0.2 --json");
  ASSERT_EQ(s.code, 0) << s.out;
  const auto t = og::test::run_cli("surface " + sample + " --out " + dir.file("bone.stl") + " --simplify 0.2");
  ASSERT_EQ(t.code, 0) << t.out;
  const auto i = og::test::run_cli("info " + sample);
  EXPECT_TRUE(fs::exists(dir.file("plan/case.json")));
  EXPECT_TRUE(fs::exists(dir.file("plan/report.txt")));
  EXPECT_EQ(files_holding(dir.path(), ids), std::vector<std::string>{});
  EXPECT_EQ(texts_holding(r.out + s.out + t.out + i.out, ids), std::vector<std::string>{});
}

TEST(Privacy, ADicomSeriesPatientNameAndIdAppearOnlyWithShowIdentifiers) {
  const nlohmann::json e = og::test::load_json("sample_dicom_expected.json");
  ASSERT_FALSE(e.empty());
  const std::string folder = e["folder"].get<std::string>();
  const std::vector<std::string> ids = {e["patient_name"].get<std::string>(), e["patient_id"].get<std::string>()};
  ASSERT_FALSE(ids[0].empty());
  ASSERT_FALSE(ids[1].empty());
  og::test::TempFolder dir;
  const auto info = og::test::run_cli("info " + folder);
  const auto json = og::test::run_cli("info " + folder + " --json");
  const auto surf = og::test::run_cli("surface " + folder + " --out " + dir.file("bone.glb") + " --simplify 0.3 --json");
  const auto stl = og::test::run_cli("surface " + folder + " --out " + dir.file("bone.stl") + " --simplify 0.3");
  ASSERT_EQ(info.code, 0) << info.out;
  ASSERT_EQ(surf.code, 0) << surf.out;
  ASSERT_EQ(stl.code, 0) << stl.out;
  EXPECT_EQ(texts_holding(info.out + json.out + surf.out + stl.out, ids),
            std::vector<std::string>{});
  EXPECT_EQ(files_holding(dir.path(), ids), std::vector<std::string>{});
  // Asked for, they are shown (so the test above would see them if they leaked).
  const auto shown = og::test::run_cli("info " + folder + " --show-identifiers");
  EXPECT_EQ(texts_holding(shown.out, ids), ids) << shown.out;
}

TEST(Privacy, TheUiCaseLineShowsIdentifiersOnlyWhenTurnedOn) {
  og::app::CaseData c;
  c.path = "/cases/2026-03/case-17.inv3";
  auto v = std::make_shared<og::Volume>();
  v->patient_name = "Doe^Jane";
  v->patient_id = "PID-4711";
  v->modality = "CT";
  c.volume = v;
  const og::app::AppState defaults;
  EXPECT_FALSE(defaults.show_identifiers);  // screenshots are anonymous by default
  const std::string hidden = og::app::case_summary_text(c, defaults.show_identifiers);
  EXPECT_EQ(hidden, "case-17.inv3");
  const std::string shown = og::app::case_summary_text(c, true);
  EXPECT_NE(shown.find("Doe^Jane"), std::string::npos) << shown;
  EXPECT_NE(shown.find("PID-4711"), std::string::npos) << shown;
}
