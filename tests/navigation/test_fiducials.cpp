// The fiducial CSV reader of `orthoguide register` (navigation/fiducials.h), and the bad inputs
// found by fuzzing it (tests/fuzz, docs/bad-input.md).
#include <gtest/gtest.h>

#include <string>

#include "engine/error.h"
#include "navigation/fiducials.h"

namespace {

using og::nav::parse_points_csv;

std::string io_error_of(const std::string& text) {
  try {
    parse_points_csv(text, "f.csv");
  } catch (const og::IoError& e) {
    return e.what();
  }
  return "";
}

TEST(FiducialCsv, ReadsHeaderCommentsAndSpaces) {
  const auto pts = parse_points_csv("Name,X,Y,Z\r\n# c\n\nF1, 1.5 ,-2,3e1\r\nF2,0,0,0\n", "f.csv");
  ASSERT_EQ(pts.size(), 2u);
  EXPECT_EQ(pts[0].name, "F1");
  EXPECT_EQ(pts[0].p_mm.x(), 1.5);
  EXPECT_EQ(pts[0].p_mm.y(), -2.0);
  EXPECT_EQ(pts[0].p_mm.z(), 30.0);
  EXPECT_EQ(pts[1].name, "F2");
}

TEST(FiducialCsv, RejectsBadLinesNamingThem) {
  EXPECT_EQ(io_error_of("F1,1,2\n"), "f.csv: line 1: needs 4 fields name,x,y,z, got 3");
  EXPECT_EQ(io_error_of("F1,1,2,3,\n"), "f.csv: line 1: needs 4 fields name,x,y,z, got 5");
  EXPECT_EQ(io_error_of(",1,2,3\n"), "f.csv: line 1: empty name");
  EXPECT_EQ(io_error_of("F1,1,nan,3\n"), "f.csv: line 1: y of 'F1' is not a number: 'nan'");
  EXPECT_EQ(io_error_of("F1,1,2,1e999\n"), "f.csv: line 1: z of 'F1' is not a number: '1e999'");
  EXPECT_EQ(io_error_of("F1,1,2,3\nF1,4,5,6\n"), "f.csv: line 2: fiducial 'F1' appears twice");
  EXPECT_EQ(io_error_of("# only\n\n"), "f.csv: no points (expected lines name,x,y,z)");
  // An embedded NUL ends the number strtod sees: the cell is rejected, not read as 3.
  EXPECT_NE(io_error_of(std::string("F1,1,2,3\0x\n", 11)).find("z of 'F1' is not a number"), std::string::npos);
}

}  // namespace
