// Inputs found by the fuzz harnesses (tests/fuzz, docs/bad-input.md) that once escaped the
// parsers' declared errors; each test is named after its input.
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <unistd.h>

#include "engine/error.h"
#include "navigation/chain_files.h"
#include "navigation/recording.h"
#include "navigation/registration_body.h"
#include "navigation/scenario.h"

namespace {

std::string temp_file(const std::string& name, const std::string& text) {
  const std::string path = std::string("/tmp/og-fuzzreg-").append(std::to_string(::getpid())).append("-").append(name);
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

// crash-38047c3f (found on markups JSON): a number beyond double's range makes nlohmann::json
// throw out_of_range.406 rather than parse_error; the same catch was missing here.
TEST(FuzzRegressions, ScenarioNumberOverflow_crash_38047c3f) {
  EXPECT_THROW(og::nav::parse_scenario(R"({"version": 1, "seed": 1e999})", "s.json"), og::ArgumentError);
}

TEST(FuzzRegressions, RegistrationBodyNumberOverflow_crash_38047c3f) {
  const std::string path = temp_file("body.json", R"({"format":"orthoguide-registration-body","version":1e999})");
  try {
    og::nav::read_registration_body(path);
    FAIL() << "accepted a number beyond double's range";
  } catch (const og::IoError& e) {
    EXPECT_NE(std::string(e.what()).find("number overflow"), std::string::npos) << e.what();
  }
  ::unlink(path.c_str());
}

TEST(FuzzRegressions, RecordingNumberOverflow_crash_38047c3f) {
  const std::string path = temp_file("rec.jsonl", "{\"format\":\"orthoguide-tracker-recording\",\"version\":1e999}\n");
  EXPECT_THROW(og::nav::read_recording(path), og::IoError);
  ::unlink(path.c_str());
}

// The same input in the guide's registration and calibration files (fuzz_chain_files).
TEST(FuzzRegressions, ChainFilesNumberOverflow_crash_38047c3f) {
  EXPECT_THROW(og::nav::parse_registration_result(R"({"T_ct_tracker": [[1e999]]})", "reg.json"), og::IoError);
  EXPECT_THROW(og::nav::parse_chain_calibration(R"({"version": 1e999})", "cal.json"), og::IoError);
}

}  // namespace
