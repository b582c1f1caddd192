// Landmarks: the standard set, the LandmarkSet's rules (never a duplicate name or point), and the
// Slicer markups JSON and CSV formats (round trips, hand-written Slicer files, malformed input that
// must throw og::IoError naming the file and the line or field).
#include <gtest/gtest.h>

#include "../engine/test_support.h"
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "engine/error.h"
#include "planning/landmarks.h"

namespace fs = std::filesystem;
using og::plan::Landmark;
using og::plan::LandmarkSet;

namespace {
using Scratch = og::test::TempFolder;

void write_text(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
  ASSERT_TRUE(f.good()) << path;
}

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

std::string io_error(const std::function<void()>& f) { return og::test::io_error_of(f); }
std::string argument_error(const std::function<void()>& f) { return og::test::argument_error_of(f); }

#define EXPECT_HAS(haystack, needle) EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << (haystack)

/// A set with awkward coordinates (tiny, negative, many digits), standard and free names, segments.
LandmarkSet sample_set() {
  LandmarkSet s;
  s.add("N", {1.25, -98.5, 120.0}, "skull");
  s.add("ANS", {0.1, -95.123456789012345, 60.000000000001}, "maxilla");
  s.add("U1", {-1e-7, -90.0, 40.5}, "maxilla");
  s.add("Go-L", {48.75, -20.0, 30.0});
  s.add("my point 7", {-123.456, 1e5, -3.0e-3});
  return s;
}

}  // namespace

// ---- the standard set ------------------------------------------------------------------------------

TEST(Landmarks, StandardNamesUniqueAndComplete) {
  const std::vector<std::string> expected = {"N",   "S",  "Or-L", "Or-R", "Po-L", "Po-R", "ANS",  "PNS",
                                             "A",   "B",  "Pog",  "Me",   "Gn",   "Go-L", "Go-R", "U1",
                                             "L1",  "U6-L", "U6-R", "L6-L", "L6-R", "UDM", "LDM"};
  const auto& standard = og::plan::standard_landmarks();
  ASSERT_EQ(standard.size(), expected.size());
  std::set<std::string> seen;
  for (size_t i = 0; i < standard.size(); ++i) {
    const std::string name(standard[i].name);
    EXPECT_EQ(name, expected[i]);
    EXPECT_TRUE(seen.insert(name).second) << "duplicate " << name;
    EXPECT_EQ(og::plan::landmark_name_problem(name), "") << name;
    const std::string description(standard[i].description);
    EXPECT_FALSE(description.empty()) << name;
    EXPECT_EQ(description.find('\n'), std::string::npos) << name;
    EXPECT_EQ(og::plan::find_standard_landmark(name), &standard[i]);
  }
  EXPECT_HAS(std::string(og::plan::find_standard_landmark("U6-L")->description), "mesiobuccal");
  EXPECT_EQ(og::plan::find_standard_landmark("n"), nullptr);  // case-sensitive
  EXPECT_EQ(og::plan::find_standard_landmark("Cusp 3"), nullptr);
}

TEST(Landmarks, NameRules) {
  using og::plan::landmark_name_problem;
  EXPECT_EQ(landmark_name_problem("Cusp 3 (left)"), "");
  EXPECT_EQ(landmark_name_problem(std::string(64, 'a')), "");
  EXPECT_HAS(landmark_name_problem(""), "empty");
  EXPECT_HAS(landmark_name_problem(std::string(65, 'a')), "at most 64");
  EXPECT_HAS(landmark_name_problem("a,b"), "comma");
  EXPECT_HAS(landmark_name_problem("a\"b"), "quote");
  EXPECT_HAS(landmark_name_problem("U1'"), "quote");
  EXPECT_HAS(landmark_name_problem("a\nb"), "0x0a");
  EXPECT_HAS(landmark_name_problem("a\tb"), "0x09");
  EXPECT_HAS(landmark_name_problem("caf\xc3\xa9"), "non-ASCII");
  EXPECT_HAS(landmark_name_problem(" N"), "space");
  EXPECT_HAS(landmark_name_problem("N "), "space");
}

// ---- LandmarkSet -----------------------------------------------------------------------------------

TEST(LandmarkSet, AddFindListKeepOrder) {
  LandmarkSet s;
  EXPECT_TRUE(s.empty());
  s.add("S", {0, 10, 80});
  s.add("N", {0, -90, 100}, "skull");
  s.add(Landmark{"free", {1, 2, 3}, ""});
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s.list()[0].name, "S");
  EXPECT_EQ(s.list()[1].name, "N");
  EXPECT_EQ(s.list()[2].name, "free");
  ASSERT_NE(s.find("N"), nullptr);
  EXPECT_EQ(s.find("N")->p_ct_mm, Eigen::Vector3d(0, -90, 100));
  EXPECT_EQ(s.find("N")->segment, "skull");
  EXPECT_EQ(s.find("S")->segment, "");
  EXPECT_EQ(s.find("missing"), nullptr);
}

TEST(LandmarkSet, RejectsDuplicateName) {
  LandmarkSet s;
  s.add("N", {0, 0, 0});
  const std::string msg = argument_error([&] { s.add("N", {5, 5, 5}); });
  EXPECT_HAS(msg, "'N'");
  EXPECT_HAS(msg, "already exists");
  EXPECT_EQ(s.size(), 1u);
  EXPECT_EQ(s.find("N")->p_ct_mm, Eigen::Vector3d::Zero());
}

TEST(LandmarkSet, RejectsDuplicatePosition) {
  LandmarkSet s;
  s.add("ANS", {1, 2, 3});
  std::string msg = argument_error([&] { s.add("A", {1, 2, 3}); });
  EXPECT_HAS(msg, "'A'");
  EXPECT_HAS(msg, "'ANS'");
  EXPECT_HAS(msg, "duplicates");
  msg = argument_error([&] { s.add("A", {1 + 5e-7, 2, 3}); });  // within 1e-6 mm
  EXPECT_HAS(msg, "'ANS'");
  EXPECT_EQ(s.size(), 1u);
  s.add("A", {1 + 2e-6, 2, 3});  // just beyond the tolerance: a distinct point
  EXPECT_EQ(s.size(), 2u);
}

TEST(LandmarkSet, RejectsBadArguments) {
  LandmarkSet s;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_HAS(argument_error([&] { s.add("N", {nan, 0, 0}); }), "not finite");
  EXPECT_HAS(argument_error([&] { s.add("N", {0, inf, 0}); }), "not finite");
  EXPECT_HAS(argument_error([&] { s.add("", {0, 0, 0}); }), "empty");
  EXPECT_HAS(argument_error([&] { s.add("a,b", {0, 0, 0}); }), "comma");
  EXPECT_HAS(argument_error([&] { s.add("N", {0, 0, 0}, "bad\nsegment"); }), "segment");
  EXPECT_TRUE(s.empty());
}

TEST(LandmarkSet, Move) {
  LandmarkSet s;
  s.add("A", {0, 0, 0});
  s.add("B", {10, 0, 0});
  s.move("A", {0, 0, 0});  // onto its own position
  s.move("A", {1, 2, 3});
  EXPECT_EQ(s.find("A")->p_ct_mm, Eigen::Vector3d(1, 2, 3));
  const std::string msg = argument_error([&] { s.move("A", {10, 0, 0}); });
  EXPECT_HAS(msg, "'A'");
  EXPECT_HAS(msg, "'B'");
  EXPECT_EQ(s.find("A")->p_ct_mm, Eigen::Vector3d(1, 2, 3));
  EXPECT_HAS(argument_error([&] { s.move("C", {5, 5, 5}); }), "'C': no such landmark");
  EXPECT_HAS(argument_error([&] { s.move("A", {std::numeric_limits<double>::quiet_NaN(), 0, 0}); }), "not finite");
  EXPECT_EQ(s.find("A")->p_ct_mm, Eigen::Vector3d(1, 2, 3));
}

TEST(LandmarkSet, Rename) {
  LandmarkSet s;
  s.add("F-1", {0, 0, 0}, "maxilla");
  s.add("F-2", {1, 0, 0});
  s.add("F-3", {2, 0, 0});
  s.rename("F-2", "ANS");
  EXPECT_EQ(s.list()[1].name, "ANS");  // keeps its place
  EXPECT_EQ(s.list()[1].p_ct_mm, Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(s.find("F-2"), nullptr);
  s.rename("ANS", "ANS");  // no-op
  const std::string msg = argument_error([&] { s.rename("F-1", "F-3"); });
  EXPECT_HAS(msg, "'F-3'");
  EXPECT_HAS(msg, "already exists");
  EXPECT_HAS(argument_error([&] { s.rename("F-1", "x\"y"); }), "quote");
  EXPECT_HAS(argument_error([&] { s.rename("nope", "Z"); }), "'nope': no such landmark");
  EXPECT_EQ(s.find("F-1")->segment, "maxilla");
}

TEST(LandmarkSet, Remove) {
  LandmarkSet s;
  s.add("A", {0, 0, 0});
  s.add("B", {1, 0, 0});
  s.add("C", {2, 0, 0});
  s.remove("B");
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.list()[0].name, "A");
  EXPECT_EQ(s.list()[1].name, "C");
  EXPECT_HAS(argument_error([&] { s.remove("B"); }), "'B': no such landmark");
  s.add("B", {1, 0, 0});  // the freed name and position can be used again
  EXPECT_EQ(s.list()[2].name, "B");
}

TEST(LandmarkSet, AssignSegment) {
  LandmarkSet s;
  s.add("U1", {0, 0, 0});
  s.assign_segment("U1", "maxilla");
  EXPECT_EQ(s.find("U1")->segment, "maxilla");
  s.assign_segment("U1", "");
  EXPECT_EQ(s.find("U1")->segment, "");
  EXPECT_HAS(argument_error([&] { s.assign_segment("U1", "a,b"); }), "segment name");
  EXPECT_HAS(argument_error([&] { s.assign_segment("L1", "mandible"); }), "'L1': no such landmark");
}

TEST(LandmarkSet, Equality) {
  LandmarkSet a, b;
  a.add("A", {0, 0, 0});
  a.add("B", {1, 0, 0});
  b.add("A", {0, 0, 0});
  b.add("B", {1, 0, 0});
  EXPECT_TRUE(a == b);
  b.assign_segment("B", "mandible");
  EXPECT_FALSE(a == b);
  LandmarkSet c;
  c.add("B", {1, 0, 0});
  c.add("A", {0, 0, 0});
  EXPECT_FALSE(a == c);  // order matters
  b.assign_segment("B", "");
  b.move("B", {1, 0, 1e-9});
  EXPECT_FALSE(a == b);  // exact positions
}

// ---- Slicer markups JSON ---------------------------------------------------------------------------

TEST(LandmarkJson, RoundTrip) {
  Scratch dir;
  const std::string path = dir.file("landmarks.mrk.json");
  const LandmarkSet s = sample_set();
  og::plan::write_landmarks_markups_json(path, s);
  EXPECT_TRUE(og::plan::read_landmarks_markups_json(path) == s);
  EXPECT_TRUE(og::plan::read_landmarks(path) == s);

  const LandmarkSet empty;
  og::plan::write_landmarks_markups_json(path, empty);
  EXPECT_TRUE(og::plan::read_landmarks_markups_json(path).empty());
}

TEST(LandmarkJson, WrittenFieldsAreSlicerMarkups) {
  Scratch dir;
  const std::string path = dir.file("landmarks.mrk.json");
  const LandmarkSet s = sample_set();
  og::plan::write_landmarks(path, s);
  const nlohmann::json j = nlohmann::json::parse(read_text(path));
  EXPECT_EQ(j.at("@schema"),
            "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/"
            "markups-schema-v1.0.3.json#");
  ASSERT_EQ(j.at("markups").size(), 1u);
  const nlohmann::json& m = j.at("markups")[0];
  EXPECT_EQ(m.at("type"), "Fiducial");
  EXPECT_EQ(m.at("coordinateSystem"), "LPS");
  EXPECT_EQ(m.at("coordinateUnits"), "mm");
  const nlohmann::json& cps = m.at("controlPoints");
  ASSERT_EQ(cps.size(), s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    const Landmark& l = s.list()[i];
    const nlohmann::json& cp = cps[i];
    EXPECT_EQ(cp.at("id"), std::to_string(i + 1));
    EXPECT_EQ(cp.at("label"), l.name);
    ASSERT_EQ(cp.at("position").size(), 3u);
    for (size_t k = 0; k < 3; ++k) EXPECT_EQ(cp.at("position")[k].get<double>(), l.p_ct_mm[int(k)]);
    EXPECT_EQ(cp.at("positionStatus"), "defined");
    EXPECT_EQ(cp.at("orientation").size(), 9u);
    if (l.segment.empty())
      EXPECT_FALSE(cp.contains("orthoguideSegment"));
    else
      EXPECT_EQ(cp.at("orthoguideSegment"), l.segment);
    const auto* standard = og::plan::find_standard_landmark(l.name);
    EXPECT_EQ(cp.at("description"), standard ? std::string(standard->description) : std::string());
  }
}

// A file in the shape 3D Slicer saves (positions in RAS, as older Slicer versions wrote them), with
// a placeholder point never placed and a line markup that is not a landmark list.
TEST(LandmarkJson, ReadsSlicerFileInRas) {
  Scratch dir;
  const std::string path = dir.file("slicer.mrk.json");
  write_text(path, R"({
    "@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
    "markups": [
        {
            "type": "Line",
            "coordinateSystem": "RAS",
            "controlPoints": [
                { "id": "1", "label": "L-1", "position": [0.0, 0.0, 0.0] },
                { "id": "2", "label": "L-2", "position": [1.0, 0.0, 0.0] }
            ]
        },
        {
            "type": "Fiducial",
            "coordinateSystem": "RAS",
            "coordinateUnits": "mm",
            "locked": false,
            "fixedNumberOfControlPoints": false,
            "labelFormat": "%N-%d",
            "lastUsedControlPointNumber": 3,
            "controlPoints": [
                {
                    "id": "1", "label": "N", "description": "", "associatedNodeID": "vtkMRMLScalarVolumeNode1",
                    "position": [-1.5, 92.25, 118.0],
                    "orientation": [-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0],
                    "selected": true, "locked": false, "visibility": true, "positionStatus": "defined"
                },
                {
                    "id": "2", "label": "F-2", "description": "",
                    "position": [0.0, 0.0, 0.0],
                    "selected": true, "locked": false, "visibility": true, "positionStatus": "undefined"
                },
                {
                    "id": "3", "label": "Go-R", "description": "", "associatedNodeID": "",
                    "position": [-47, 18.5, 31],
                    "selected": true, "locked": false, "visibility": true, "positionStatus": "defined"
                }
            ],
            "measurements": [],
            "display": { "visibility": true, "opacity": 1.0, "color": [0.4, 1.0, 1.0], "glyphType": "Sphere3D" }
        }
    ]
})");
  const LandmarkSet s = og::plan::read_landmarks_markups_json(path);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.list()[0].name, "N");
  EXPECT_EQ(s.list()[0].p_ct_mm, Eigen::Vector3d(1.5, -92.25, 118.0));  // x, y negated
  EXPECT_EQ(s.list()[0].segment, "");
  EXPECT_EQ(s.list()[1].name, "Go-R");
  EXPECT_EQ(s.list()[1].p_ct_mm, Eigen::Vector3d(47, -18.5, 31));
}

// The example of Slicer's documentation: LPS, labels and positions only.
TEST(LandmarkJson, ReadsMinimalLpsFile) {
  const LandmarkSet s = og::plan::parse_landmarks_markups_json(
      R"({"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.0.json#",
"markups": [{"type": "Fiducial", "coordinateSystem": "LPS", "controlPoints": [
    { "label": "F-1", "position": [-53.388409961685827, -73.33572796934868, 0.0] },
    { "label": "F-2", "position": [49.8682950191571, -88.58955938697324, 0.0] },
    { "label": "F-3", "position": [-25.22749042145594, 59.255268199233729, 0.0], "orthoguideSegment": "maxilla" }
]}]})",
      "doc.mrk.json");
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s.list()[0].p_ct_mm, Eigen::Vector3d(-53.388409961685827, -73.33572796934868, 0.0));
  EXPECT_EQ(s.list()[2].name, "F-3");
  EXPECT_EQ(s.list()[2].segment, "maxilla");

  // No coordinateSystem means LPS; micrometres become mm.
  const LandmarkSet um = og::plan::parse_landmarks_markups_json(
      R"({"markups": [{"type": "Fiducial", "coordinateUnits": "um", "controlPoints": [
          { "label": "A", "position": [1000, -2500, 3] } ]}]})",
      "um.mrk.json");
  ASSERT_EQ(um.size(), 1u);
  EXPECT_DOUBLE_EQ(um.list()[0].p_ct_mm.x(), 1.0);
  EXPECT_DOUBLE_EQ(um.list()[0].p_ct_mm.y(), -2.5);
  EXPECT_DOUBLE_EQ(um.list()[0].p_ct_mm.z(), 0.003);
}

TEST(LandmarkJson, BadFilesNameTheField) {
  Scratch dir;
  const std::string path = dir.file("bad.mrk.json");
  const auto read_bad = [&](const std::string& text) {
    write_text(path, text);
    const std::string msg = io_error([&] { og::plan::read_landmarks_markups_json(path); });
    EXPECT_HAS(msg, path);
    return msg;
  };
  const std::string head = R"({"markups": [{"type": "Fiducial", "controlPoints": [)";
  const std::string tail = "]}]}";

  // Truncated: the JSON parser's position.
  std::string msg = read_bad(head + R"({"label": "N", "position": [1, 2)");
  EXPECT_HAS(msg, "not valid JSON");
  EXPECT_HAS(msg, "line 1");
  EXPECT_HAS(read_bad(""), "not valid JSON");

  // Wrong types.
  EXPECT_HAS(read_bad("[1, 2, 3]"), "top level: expected an object, got array");
  EXPECT_HAS(read_bad(R"({"markups": {"type": "Fiducial"}})"), "markups: expected an array, got object");
  EXPECT_HAS(read_bad(head + R"({"label": "N", "position": "1,2,3"})" + tail),
             "markups[0].controlPoints[0].position: expected an array of 3 numbers, got string");
  EXPECT_HAS(read_bad(head + R"({"label": "N", "position": [1, 2]})" + tail),
             "markups[0].controlPoints[0].position: expected an array of 3 numbers, got an array of 2");
  EXPECT_HAS(read_bad(head + R"({"label": "N", "position": [1, "2", 3]})" + tail),
             "markups[0].controlPoints[0].position[1]: expected a number, got string");
  EXPECT_HAS(read_bad(head + R"({"label": 7, "position": [1, 2, 3]})" + tail),
             "markups[0].controlPoints[0].label: expected a string, got number");
  EXPECT_HAS(read_bad(head + R"({"label": "N", "position": [1, 2, 3]}, 5)" + tail),
             "markups[0].controlPoints[1]: expected an object, got number");
  EXPECT_HAS(read_bad(R"({"markups": [{"type": "Fiducial", "coordinateSystem": "XYZ", "controlPoints": []}]})"),
             "markups[0].coordinateSystem: 'XYZ' is not LPS or RAS");
  EXPECT_HAS(read_bad(R"({"markups": [{"type": "Fiducial", "coordinateUnits": "cm", "controlPoints": []}]})"),
             "markups[0].coordinateUnits: 'cm' is not a supported unit");

  // Missing parts.
  EXPECT_HAS(read_bad(R"({"markups": [{"type": "Fiducial"}]})"), "markups[0].controlPoints: missing");
  EXPECT_HAS(read_bad(R"({"@schema": "x"})"), "markups: missing");
  EXPECT_HAS(read_bad(R"({"markups": [{"type": "Line", "controlPoints": []}]})"), "no markup of type Fiducial");
  EXPECT_HAS(read_bad(R"({"markups": [{"controlPoints": []}]})"), "markups[0].type: missing");
  EXPECT_HAS(read_bad(head + R"({"position": [1, 2, 3]})" + tail), "markups[0].controlPoints[0].label: missing");
  EXPECT_HAS(read_bad(head + R"({"label": "N"})" + tail), "markups[0].controlPoints[0].position: missing");

  // Values the landmark rules reject.
  msg = read_bad(head + R"({"label": "N", "position": [1, 2, 3]}, {"label": "N", "position": [4, 5, 6]})" + tail);
  EXPECT_HAS(msg, "markups[0].controlPoints[1]");
  EXPECT_HAS(msg, "'N': already exists");
  msg = read_bad(head + R"({"label": "A", "position": [1, 2, 3]}, {"label": "B", "position": [1, 2, 3]})" + tail);
  EXPECT_HAS(msg, "markups[0].controlPoints[1]");
  EXPECT_HAS(msg, "duplicates landmark 'A'");
  EXPECT_HAS(read_bad(head + R"({"label": "", "position": [1, 2, 3]})" + tail),
             "markups[0].controlPoints[0].label: '' is empty");
  EXPECT_HAS(read_bad(head + R"({"label": "a,b", "position": [1, 2, 3]})" + tail), "comma");
  EXPECT_HAS(read_bad(head + R"({"label": "N", "position": [1, 2, 3], "positionStatus": "maybe"})" + tail),
             "markups[0].controlPoints[0].positionStatus");
  EXPECT_HAS(read_bad(head + R"({"label": "N", "position": [1, 2, 3], "orthoguideSegment": 3})" + tail),
             "markups[0].controlPoints[0].orthoguideSegment: expected a string");

  // A missing file.
  EXPECT_HAS(io_error([&] { og::plan::read_landmarks_markups_json(dir.file("none.mrk.json")); }), "none.mrk.json");
}

// ---- CSV --------------------------------------------------------------------------------------------

TEST(LandmarkCsv, RoundTrip) {
  Scratch dir;
  const std::string path = dir.file("landmarks.csv");
  const LandmarkSet s = sample_set();
  og::plan::write_landmarks_csv(path, s);
  EXPECT_HAS(read_text(path), "name,x,y,z,segment\n");
  EXPECT_TRUE(og::plan::read_landmarks_csv(path) == s);
  EXPECT_TRUE(og::plan::read_landmarks(path) == s);

  // Without segments the file is plain name,x,y,z.
  LandmarkSet plain;
  plain.add("N", {0.5, -1, 2});
  plain.add("S", {3, 4, -5.25});
  og::plan::write_landmarks(path, plain);
  const std::string text = read_text(path);
  EXPECT_HAS(text, "name,x,y,z\nN,0.5,-1,2\nS,3,4,-5.25\n");
  EXPECT_TRUE(og::plan::read_landmarks_csv(path) == plain);
}

TEST(LandmarkCsv, APlannedCasesCsvHoldsBothPositionsAndReadsBackAsTheInitialOnes) {
  LandmarkSet initial, planned;
  initial.add("N", {0.5, -1, 2}, "skull");
  initial.add("U1", {126.25, -206.5, 0}, "maxilla");
  initial.add("B", {1, 2, 3});  // not in the planned set: both columns give its initial place
  planned.add("N", {0.5, -1, 2}, "skull");
  planned.add("U1", {126.25, -211.5, 3}, "maxilla");
  const std::string text = og::plan::format_landmarks_csv_initial_planned(initial, planned);
  EXPECT_HAS(text, "name,segment,initial_x_mm,initial_y_mm,initial_z_mm,planned_x_mm,planned_y_mm,planned_z_mm\n");
  EXPECT_HAS(text, "\nU1,maxilla,126.25,-206.5,0,126.25,-211.5,3\n");
  EXPECT_HAS(text, "\nB,,1,2,3,1,2,3\n");
  // Imported, it gives the landmarks where the CT has them (a plan replays from those).
  EXPECT_TRUE(og::plan::parse_landmarks_csv(text, "case/landmarks.csv") == initial);
  const std::string bad = "name,segment,initial_x_mm,initial_y_mm,initial_z_mm,planned_x_mm,planned_y_mm,planned_z_mm\nU1,maxilla,1,2,3,4,x,6\n";
  EXPECT_HAS(io_error([&] { og::plan::parse_landmarks_csv(bad, "b.csv"); }), "b.csv: line 2, field planned_y_mm: 'x' is not a finite number");
  EXPECT_HAS(io_error([&] { og::plan::parse_landmarks_csv("name,segment,initial_x_mm,initial_y_mm,initial_z_mm,planned_x_mm,planned_y_mm,planned_z_mm\nU1,maxilla,1,2,3\n", "c.csv"); }),
             "c.csv: line 2: expected 8 fields");
}

TEST(LandmarkCsv, ReadsHandWrittenFile) {
  const LandmarkSet s = og::plan::parse_landmarks_csv(
      "\xEF\xBB\xBF# exported by hand\r\n"
      "\r\n"
      "Name, X, Y, Z\r\n"
      "  # a comment\r\n"
      "N , +1.5, -2e1 , 3\r\n"
      "Cusp 3,0,0,1e-3\r\n",
      "hand.csv");
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.list()[0].name, "N");
  EXPECT_EQ(s.list()[0].p_ct_mm, Eigen::Vector3d(1.5, -20, 3));
  EXPECT_EQ(s.list()[1].name, "Cusp 3");
  EXPECT_EQ(s.list()[1].p_ct_mm, Eigen::Vector3d(0, 0, 1e-3));
  EXPECT_TRUE(og::plan::parse_landmarks_csv("name,x,y,z\n", "empty.csv").empty());
}

TEST(LandmarkCsv, BadFilesNameTheLine) {
  Scratch dir;
  const std::string path = dir.file("bad.csv");
  const auto read_bad = [&](const std::string& text) {
    write_text(path, text);
    const std::string msg = io_error([&] { og::plan::read_landmarks_csv(path); });
    EXPECT_HAS(msg, path);
    return msg;
  };
  const std::string header = "# comment\nname,x,y,z\n";  // data starts on line 3

  EXPECT_HAS(read_bad(header + "N,1,2\n"), "line 3: expected 4 fields (name,x,y,z), got 3");
  EXPECT_HAS(read_bad(header + "N,1,2,3,4\n"), "line 3: expected 4 fields (name,x,y,z), got 5");
  EXPECT_HAS(read_bad(header + "N,1,abc,3\n"), "line 3, field y: 'abc' is not a finite number");
  EXPECT_HAS(read_bad(header + "N,1.5mm,2,3\n"), "line 3, field x: '1.5mm'");
  EXPECT_HAS(read_bad(header + "N,1,2,\n"), "line 3, field z: ''");
  EXPECT_HAS(read_bad(header + "N,1,2,nan\n"), "line 3, field z: 'nan'");
  EXPECT_HAS(read_bad(header + "N,1,2,1e999\n"), "line 3, field z: '1e999'");
  EXPECT_HAS(read_bad(header + "N,+-1,2,3\n"), "line 3, field x: '+-1'");
  EXPECT_HAS(read_bad(header + "N,1,2,3\nS,4,5,6\nN,7,8,9\n"), "line 5: landmark 'N': already exists");
  EXPECT_HAS(read_bad(header + "N,1,2,3\nS,1,2,3\n"), "line 4: landmark 'S'");
  EXPECT_HAS(read_bad(header + ",1,2,3\n"), "line 3, field name: '' is empty");
  EXPECT_HAS(read_bad(header + "\"N\",1,2,3\n"), "line 3, field name");
  EXPECT_HAS(read_bad("name,x,y,z,segment\nN,1,2,3,bad\"seg\n"), "line 2, field segment");
  EXPECT_HAS(read_bad("label,x,y,z\nN,1,2,3\n"), "line 1: expected the header 'name,x,y,z'");
  EXPECT_HAS(read_bad("N,1,2,3\n"), "line 1: expected the header");
  EXPECT_HAS(read_bad(""), "no header line");
  EXPECT_HAS(read_bad("# only a comment\n"), "no header line");
}

// ---- by file name, and failed writes -----------------------------------------------------------------

TEST(LandmarkFiles, FormatByNameAndFailedWrites) {
  Scratch dir;
  const LandmarkSet s = sample_set();
  EXPECT_HAS(io_error([&] { og::plan::write_landmarks(dir.file("x.txt"), s); }), "unknown landmark file type");
  EXPECT_HAS(io_error([&] { og::plan::read_landmarks(dir.file("x.txt")); }), "unknown landmark file type");

  // Upper-case extensions are recognised.
  og::plan::write_landmarks(dir.file("X.CSV"), s);
  EXPECT_TRUE(og::plan::read_landmarks(dir.file("X.CSV")) == s);

  // A write into a missing folder throws and leaves nothing behind.
  const std::string missing = dir.file("no/such/folder/l.mrk.json");
  EXPECT_HAS(io_error([&] { og::plan::write_landmarks(missing, s); }), missing);
  EXPECT_FALSE(fs::exists(missing));

  // A failed read of a bad file leaves the good file next to it untouched.
  const std::string good = dir.file("good.csv");
  og::plan::write_landmarks(good, s);
  const std::string before = read_text(good);
  EXPECT_HAS(io_error([&] { og::plan::write_landmarks(dir.file("good.csv/inner.csv"), s); }), "inner.csv");
  EXPECT_EQ(read_text(good), before);
}
