#pragma once
// Landmarks: named 3D points on the patient's anatomy, in the CT frame (DICOM patient LPS, mm:
// +x left, +y posterior, +z superior; see engine/volume.h), each optionally assigned to the bone
// segment it lies on (so that it can move with it).
//
// A LandmarkSet keeps them in the order they were added. Placement is exact and never duplicates:
// no two landmarks share a name, and no two lie within kLandmarkDuplicateTolerance_mm of each other.
//
// Files: 3D Slicer markups JSON (`.mrk.json`, one "Fiducial" markup; read in LPS or RAS, written
// in LPS) and CSV (`name,x,y,z`, LPS mm). Readers and writers throw og::IoError(path, problem),
// the problem naming the line or the JSON field that is wrong; writers replace the file atomically.
#include <Eigen/Core>
#include <string>
#include <string_view>
#include <vector>

namespace og::plan {

/// Two landmarks closer than this (Euclidean distance, mm) are the same point: rejected.
inline constexpr double kLandmarkDuplicateTolerance_mm = 1e-6;
/// Longest landmark or segment name, in bytes.
inline constexpr size_t kMaxLandmarkNameLength = 64;

/// One named point.
struct Landmark {
  std::string name;         ///< unique within its set; see landmark_name_problem() for the rules
  Eigen::Vector3d p_ct_mm = Eigen::Vector3d::Zero();  ///< position in the CT frame (LPS), mm; always finite
  std::string segment;      ///< the bone segment it belongs to ("" = not assigned)

  friend bool operator==(const Landmark& a, const Landmark& b) {
    return a.name == b.name && a.p_ct_mm == b.p_ct_mm && a.segment == b.segment;
  }
};

/// An entry of the standard orthognathic set: its abbreviation and a one-line description.
struct StandardLandmark {
  std::string_view name;         ///< e.g. "ANS", "Go-L"
  std::string_view description;  ///< e.g. "Anterior nasal spine: tip of the anterior nasal spine"
};

/// The standard orthognathic (cephalometric) landmarks, in a fixed order (cranial base, orbit and
/// ear, maxilla, mandible, teeth): N, S, Or-L, Or-R, Po-L, Po-R, ANS, PNS, A, B, Pog, Me, Gn, Go-L,
/// Go-R, U1, L1, U6-L, U6-R, L6-L, L6-R, UDM, LDM. Bilateral ones end in "-L" / "-R" (patient left /
/// right). Names are unique. Landmarks may also carry free names (see landmark_name_problem()).
const std::vector<StandardLandmark>& standard_landmarks();

/// The standard landmark called `name` (exact, case-sensitive match), or nullptr for a free name.
const StandardLandmark* find_standard_landmark(std::string_view name);

/// Why `name` cannot name a landmark, or "" when it can. A name is 1 to kMaxLandmarkNameLength
/// bytes of printable ASCII (space to '~'), without commas, double or single quotes, and without
/// leading or trailing spaces. The same rules apply to segment names (which may also be empty).
std::string landmark_name_problem(std::string_view name);

/// An ordered list of landmarks with unique names and distinct positions. Every mutator validates
/// its arguments and throws og::ArgumentError naming the landmark (and leaves the set unchanged)
/// when a name is invalid, unknown or taken, a position is not finite, or a position lies within
/// kLandmarkDuplicateTolerance_mm of another landmark's.
class LandmarkSet {
 public:
  /// Appends a landmark at p_ct_mm (CT frame, mm) with the given segment ("" = none).
  void add(const std::string& name, const Eigen::Vector3d& p_ct_mm, const std::string& segment = "");
  /// Appends `landmark` (validated as add() does).
  void add(const Landmark& landmark) { add(landmark.name, landmark.p_ct_mm, landmark.segment); }
  /// Moves landmark `name` to p_ct_mm (CT frame, mm). Moving it onto its own position is allowed;
  /// onto another landmark's is not.
  void move(const std::string& name, const Eigen::Vector3d& p_ct_mm);
  /// Renames landmark `old_name` to `new_name`, keeping its place in the order. Renaming to the
  /// same name is a no-op; to another landmark's name throws.
  void rename(const std::string& old_name, const std::string& new_name);
  /// Removes landmark `name`; the others keep their order.
  void remove(const std::string& name);
  /// Assigns landmark `name` to `segment` ("" = unassign).
  void assign_segment(const std::string& name, const std::string& segment);

  /// The landmark called `name`, or nullptr. The pointer is valid until the set is next modified.
  const Landmark* find(std::string_view name) const;
  /// All landmarks, in order.
  const std::vector<Landmark>& list() const { return landmarks_; }
  size_t size() const { return landmarks_.size(); }
  bool empty() const { return landmarks_.empty(); }

  /// Same landmarks (names, exact positions, segments) in the same order.
  friend bool operator==(const LandmarkSet& a, const LandmarkSet& b) { return a.landmarks_ == b.landmarks_; }

 private:
  std::vector<Landmark>::iterator find_or_throw(const std::string& name);
  /// Throws if p_ct_mm is not finite or lies within the tolerance of any landmark but `except`.
  void check_position(const std::string& name, const Eigen::Vector3d& p_ct_mm, const Landmark* except) const;

  std::vector<Landmark> landmarks_;
};

// ---- 3D Slicer markups JSON ----------------------------------------------------------------------

/// The markups schema URL this project writes (`@schema`).
inline constexpr std::string_view kSlicerMarkupsSchema_v1_0_3 =
    "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/"
    "markups-schema-v1.0.3.json#";

/// Parses the text of a Slicer markups file. Every markup of type "Fiducial" is read (others are
/// skipped; at least one must be there), its control points in order: `label` becomes the name,
/// `position` the point, converted to LPS from the markup's `coordinateSystem` ("LPS", the default,
/// or "RAS": x and y negated) and to mm from its `coordinateUnits` ("mm", the default, or "um"), and
/// our own optional `orthoguideSegment` string the segment. Points whose `positionStatus` is
/// "undefined" (placeholders that were never placed) are skipped. Throws og::IoError(source_name,
/// problem) naming the field, e.g. "markups[0].controlPoints[2].position: expected 3 numbers".
LandmarkSet parse_landmarks_markups_json(std::string_view text, const std::string& source_name);
/// The markups JSON text of `set`: one "Fiducial" markup in LPS, mm, with each control point's id
/// (1, 2, ...), label, description (the standard landmark's, "" for free names), position, Slicer's
/// usual per-point fields, and `orthoguideSegment` when the landmark has a segment.
std::string format_landmarks_markups_json(const LandmarkSet& set);
/// Reads a `.mrk.json` file (see parse_landmarks_markups_json). Throws og::IoError(path, problem).
LandmarkSet read_landmarks_markups_json(const std::string& path);
/// Writes `set` to `path` as markups JSON, atomically. Throws og::IoError(path, problem).
void write_landmarks_markups_json(const std::string& path, const LandmarkSet& set);

// ---- CSV --------------------------------------------------------------------------------------------

/// Parses landmark CSV: a header line `name,x,y,z` (or `name,x,y,z,segment`; case and spaces around
/// fields ignored), then one landmark per line, x y z in LPS mm. Blank lines and lines starting
/// with '#' are skipped; a UTF-8 byte-order mark and CRLF line ends are accepted. Numbers are parsed
/// whole (no trailing characters, finite). Throws og::IoError(source_name, problem) naming the line
/// and field, e.g. "line 4, field y: 'abc' is not a number" or "line 5: landmark 'N' already exists".
LandmarkSet parse_landmarks_csv(std::string_view text, const std::string& source_name);
/// The CSV text of `set`: a comment naming the frame, the header (with the segment column only when
/// some landmark has a segment), one line per landmark, coordinates with round-trip precision.
std::string format_landmarks_csv(const LandmarkSet& set);
/// The CSV of a planned case (its landmarks.csv): a comment naming the frame, then
/// `name,segment,initial_x_mm,initial_y_mm,initial_z_mm,planned_x_mm,planned_y_mm,planned_z_mm`, one
/// line per landmark of `initial` (where the CT has it) with its position in `planned` (after the
/// moves; the initial one when `planned` lacks it). parse_landmarks_csv reads it back as the initial
/// positions with their segments.
std::string format_landmarks_csv_initial_planned(const LandmarkSet& initial, const LandmarkSet& planned);
/// Reads a landmark CSV file (see parse_landmarks_csv). Throws og::IoError(path, problem).
LandmarkSet read_landmarks_csv(const std::string& path);
/// Writes `set` to `path` as CSV, atomically. Throws og::IoError(path, problem).
void write_landmarks_csv(const std::string& path, const LandmarkSet& set);

// ---- by file name -----------------------------------------------------------------------------------

/// Reads landmarks choosing the format by the file name: ".json" (including ".mrk.json") is markups
/// JSON, ".csv" is CSV (case-insensitive); anything else throws og::IoError(path, problem).
LandmarkSet read_landmarks(const std::string& path);
/// Writes landmarks choosing the format by the file name as read_landmarks() does.
void write_landmarks(const std::string& path, const LandmarkSet& set);

}  // namespace og::plan
