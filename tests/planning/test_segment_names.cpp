// anatomical_segment_names (planning/segment_names.h): which split segments take the names skull,
// maxilla and mandible from the landmarks N, U1 and L1 on them, on hand-made results.
#include <gtest/gtest.h>

#include "planning/segment_names.h"

namespace {

using og::plan::CaseResult;

CaseResult result_with(const std::vector<std::string>& segments, const std::vector<std::pair<std::string, std::string>>& landmarks) {
  CaseResult r;
  for (const std::string& s : segments) {
    og::plan::CaseSegment seg;
    seg.name = s;
    r.segments.push_back(seg);
  }
  double x = 0;
  for (const auto& [name, segment] : landmarks) r.landmarks.add(name, Eigen::Vector3d(x += 10, 0, 0), segment);
  return r;
}

std::vector<std::string> names(const std::vector<og::plan::OpName>& ops) {
  std::vector<std::string> out;
  for (const auto& o : ops) {
    EXPECT_EQ(o.by, og::plan::OpName::By::Landmark);
    out.push_back(o.segment + "@" + o.landmark);
  }
  return out;
}

TEST(SegmentNames, EachLandmarkOnASegmentOfItsOwnNamesIt) {
  const CaseResult r = result_with({"segment-1", "segment-2", "segment-3"},
                                   {{"N", "segment-1"}, {"U1", "segment-3"}, {"U6-L", "segment-3"}, {"L1", "segment-2"}});
  EXPECT_EQ(names(og::plan::anatomical_segment_names(r)),
            (std::vector<std::string>{"skull@N", "maxilla@U1", "mandible@L1"}));
}

TEST(SegmentNames, LandmarksSharingASegmentNameNeitherOfThem) {
  // U1 and N on one piece: the maxilla is not free; the mandible is.
  const CaseResult r = result_with({"segment-1", "segment-2"}, {{"N", "segment-1"}, {"U1", "segment-1"}, {"L1", "segment-2"}});
  EXPECT_EQ(names(og::plan::anatomical_segment_names(r)), (std::vector<std::string>{"mandible@L1"}));
}

TEST(SegmentNames, NamesAlreadyGivenOrTakenAndMissingLandmarksAreLeftAlone) {
  // The maxilla's segment already has a name of the user's; a segment is called skull already.
  CaseResult r = result_with({"segment-1", "upper-jaw", "skull"}, {{"N", "segment-1"}, {"U1", "upper-jaw"}});
  EXPECT_TRUE(og::plan::anatomical_segment_names(r).empty());
  // No landmarks at all, or one on no segment.
  EXPECT_TRUE(og::plan::anatomical_segment_names(result_with({"segment-1"}, {})).empty());
  EXPECT_TRUE(og::plan::anatomical_segment_names(result_with({"segment-1"}, {{"U1", ""}})).empty());
}

}  // namespace
