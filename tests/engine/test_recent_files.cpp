// The recent-files list (engine/recent_files.h): newest first, repeats and blanks dropped, bounded.
#include <gtest/gtest.h>

#include "engine/error.h"
#include "engine/recent_files.h"

TEST(RecentFiles, ReadsNewestFirstDroppingBlanksRepeatsAndSpacesAndKeepsAtMostMax) {
  const std::string text = "/cases/a.inv3\n\n  /cases/b dir/  \r\n/cases/a.inv3\n/c.nii.gz";  // no final newline
  const auto got = og::parse_recent_files(text);
  EXPECT_EQ(got, (std::vector<std::string>{"/cases/a.inv3", "/cases/b dir/", "/c.nii.gz"}));
  EXPECT_EQ(og::parse_recent_files(text, 2).size(), 2u);
  EXPECT_TRUE(og::parse_recent_files("").empty());
  EXPECT_TRUE(og::parse_recent_files(std::string("\0\n\n", 3)).empty());
  // What is written reads back.
  EXPECT_EQ(og::parse_recent_files(og::format_recent_files(got)), got);
  EXPECT_THROW(og::format_recent_files({"a\nb"}), og::ArgumentError);
}

TEST(RecentFiles, AnOpenedFileGoesFirstOnceAndTheOldestFallOff) {
  std::vector<std::string> l;
  for (const char* p : {"1", "2", "3"}) l = og::with_recent_file(l, p, 3);
  EXPECT_EQ(l, (std::vector<std::string>{"3", "2", "1"}));
  l = og::with_recent_file(l, "1", 3);
  EXPECT_EQ(l, (std::vector<std::string>{"1", "3", "2"}));
  l = og::with_recent_file(l, "4", 3);
  EXPECT_EQ(l, (std::vector<std::string>{"4", "1", "3"}));
}
