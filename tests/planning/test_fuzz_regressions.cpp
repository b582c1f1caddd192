// Inputs found by the fuzz harnesses (tests/fuzz, docs/bad-input.md) that once escaped the
// parsers' declared errors; each test is named after its input.
#include <gtest/gtest.h>

#include <string>

#include "engine/error.h"
#include "planning/landmarks.h"

namespace {

// fuzz_markups crash-38047c3f: a number literal beyond double's range made nlohmann::json throw
// out_of_range.406 (not a parse_error), which escaped as a non-og exception.
TEST(FuzzRegressions, MarkupsNumberOverflow_crash_38047c3f) {
  const std::string text = R"({"markups": [{"type": "Fiducial", "controlPoints": [{"label": "N", "position": [1e999, 0, 0]}]}]})";
  try {
    og::plan::parse_landmarks_markups_json(text, "big.mrk.json");
    FAIL() << "accepted a number beyond double's range";
  } catch (const og::IoError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("big.mrk.json: not valid JSON: number overflow", 0), 0u) << e.what();
  }
  // A 3000-digit integer (the shape of the fuzzer's input) likewise.
  const std::string digits = std::string("{\"markups\": ") + std::string(3000, '3') + "}";
  EXPECT_THROW(og::plan::parse_landmarks_markups_json(digits, "big.mrk.json"), og::IoError);
}

}  // namespace
