// orthoguide evaluate guide: the JSON summary equals statistics recomputed from the CSV of raw
// errors, the PNGs are written, the thesis's figures are printed beside ours, usage errors exit 2.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli_test_support.h"

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep)) out.push_back(cur);
  if (!s.empty() && s.back() == sep) out.emplace_back();
  return out;
}

}  // namespace

TEST(CliEvaluate, JsonMatchesCsvAndPngsWritten) {
  const std::string dir = std::filesystem::path(og::test::cli_tmp("eval_guide", "x")).parent_path().string();
  const auto r = og::test::run_cli("evaluate guide --seed 5 --json --out " + dir);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  std::ifstream csv(dir + "/errors.csv");
  ASSERT_TRUE(csv.good());
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line.rfind("condition,group,", 0), 0u);
  std::map<int, std::vector<double>> sys, conv;
  std::vector<double> clinical, truth, clinical_truth;
  int rows = 0;
  while (std::getline(csv, line)) {
    const auto f = split(line, ',');
    ASSERT_EQ(f.size(), 17u) << line;
    ++rows;
    if (f[0] == "simple") {
      sys[std::stoi(f[1])].push_back(std::stod(f[8]));
      conv[std::stoi(f[1])].push_back(std::stod(f[12]));
      truth.push_back(std::stod(f[16]));
      const double dx = std::stod(f[5]), dy = std::stod(f[6]), dz = std::stod(f[7]);
      EXPECT_NEAR(std::sqrt(dx * dx + dy * dy + dz * dz), std::stod(f[8]), 2e-6);
    } else {
      clinical.push_back(std::stod(f[8]));
      clinical_truth.push_back(std::stod(f[16]));
    }
  }
  EXPECT_EQ(rows, 12 * 6 * 5 + 7 * 8 * 5);
  ASSERT_EQ(sys.size(), 12u);
  const auto mean_sd = [](const std::vector<double>& v) {
    double m = 0, s = 0;
    for (double x : v) m += x;
    m /= static_cast<double>(v.size());
    for (double x : v) s += (x - m) * (x - m);
    return std::pair{m, std::sqrt(s / static_cast<double>(v.size() - 1))};
  };
  for (int g = 0; g < 12; ++g) {
    const auto& s = j["simple"]["surgeries"][static_cast<size_t>(g)];
    const auto [ms, ss] = mean_sd(sys[g]);
    const auto [mc, sc] = mean_sd(conv[g]);
    EXPECT_NEAR(s["system"]["mean_mm"].get<double>(), ms, 1e-5);
    EXPECT_NEAR(s["system"]["sd_mm"].get<double>(), ss, 1e-5);
    EXPECT_NEAR(s["conventional"]["mean_mm"].get<double>(), mc, 1e-5);
    EXPECT_NEAR(s["conventional"]["sd_mm"].get<double>(), sc, 1e-5);
    // Student t by hand (pooled variance, equal n).
    const double n = static_cast<double>(sys[g].size());
    const double t = (ms - mc) / std::sqrt((ss * ss + sc * sc) / 2 * (2 / n));
    EXPECT_NEAR(s["t"].get<double>(), t, 1e-3);
  }
  EXPECT_EQ(j["simple"]["surgeries"][0]["thesis_table3"]["mean_mm"].get<double>(), 0.57);
  EXPECT_NEAR(j["clinical"]["total"]["mean_mm"].get<double>(), mean_sd(clinical).first, 1e-5);
  EXPECT_EQ(j["clinical"]["thesis_table5"]["rms"]["mean_mm"].get<double>(), 0.54);
  EXPECT_NEAR(j["simple"]["true_total"]["mean_mm"].get<double>(), mean_sd(truth).first, 1e-5);
  EXPECT_NEAR(j["simple"]["true_total"]["sd_mm"].get<double>(), mean_sd(truth).second, 1e-5);
  EXPECT_NEAR(j["clinical"]["true_total"]["mean_mm"].get<double>(), mean_sd(clinical_truth).first, 1e-5);
  // The model and the averaging, as run; the budget's last row is the experiment itself.
  EXPECT_EQ(j["noise"]["model"], "realistic");
  EXPECT_EQ(j["readings"]["frames"].get<int>(), 31);
  EXPECT_NEAR(j["readings"]["hold_window_s"].get<double>(), 0.5, 1e-12);
  ASSERT_EQ(j["budget"].size(), 7u);
  EXPECT_EQ(j["budget"][6]["source"], "all together");
  EXPECT_NEAR(j["budget"][6]["system"]["mean_mm"].get<double>(), j["simple"]["system_total"]["mean_mm"].get<double>(), 1e-12);
  EXPECT_NEAR(j["budget"][6]["true"]["mean_mm"].get<double>(), j["simple"]["true_total"]["mean_mm"].get<double>(), 1e-12);
  for (const char* png : {"/simple-condition.png", "/clinical-condition.png", "/error-budget.png"}) {
    std::ifstream in(dir + png, std::ios::binary);
    char sig[8] = {};
    in.read(sig, 8);
    EXPECT_EQ(std::string(sig + 1, 3), "PNG") << png;
    EXPECT_GT(std::filesystem::file_size(dir + png), 10000u) << png;
  }
}

TEST(CliEvaluate, TextShowsThesisBesideOursAndIsDeterministic) {
  const std::string dir = std::filesystem::path(og::test::cli_tmp("eval_guide_text", "x")).parent_path().string();
  const auto a = og::test::run_cli("evaluate guide --seed 2 --out " + dir);
  ASSERT_EQ(a.code, 0) << a.out;
  for (const char* s : {"Table 3", "Table 4", "Table 5", "0.47±0.22", "1.06±0.49", "0.54±0.21", "NDI", "ANOVA", "t-test",
                        "Error budget", "tracker jitter", "systematic field", "31 frames at 60 Hz", "True error"})
    EXPECT_NE(a.out.find(s), std::string::npos) << s;
  const auto b = og::test::run_cli("evaluate guide --seed 2 --out " + dir);
  EXPECT_EQ(a.out, b.out);
  const auto c = og::test::run_cli("evaluate guide --seed 3 --out " + dir);
  EXPECT_NE(a.out, c.out);
}

TEST(CliEvaluate, UsageErrors) {
  EXPECT_EQ(og::test::run_cli("evaluate").code, 2);
  EXPECT_EQ(og::test::run_cli("evaluate nhp").code, 2);
  EXPECT_EQ(og::test::run_cli("evaluate guide --seed -1").code, 2);
  EXPECT_EQ(og::test::run_cli("evaluate guide --seed 1.5").code, 2);
  EXPECT_EQ(og::test::run_cli("evaluate guide --bogus").code, 2);
  const auto m = og::test::run_cli("evaluate guide --model gaussian");
  EXPECT_EQ(m.code, 2);
  EXPECT_NE(m.out.find("realistic or worst-case"), std::string::npos) << m.out;
}

TEST(CliEvaluate, TheWorstCaseModelReadsSingleFramesAndErrsMore) {
  const std::string dir = std::filesystem::path(og::test::cli_tmp("eval_guide_worst", "x")).parent_path().string();
  const auto w = og::test::run_cli("evaluate guide --model worst-case --json --out " + dir);
  ASSERT_EQ(w.code, 0) << w.out;
  const auto r = og::test::run_cli("evaluate guide --json --out " + dir);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto jw = nlohmann::json::parse(w.out), jr = nlohmann::json::parse(r.out);
  EXPECT_EQ(jw["noise"]["model"], "worst-case");
  EXPECT_EQ(jw["readings"]["frames"].get<int>(), 1);
  EXPECT_EQ(jw["budget"][0]["source"], "tracker noise (worst case)");
  EXPECT_GT(jw["simple"]["system_total"]["mean_mm"].get<double>(), jr["simple"]["system_total"]["mean_mm"].get<double>());
}
