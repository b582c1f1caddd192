#pragma once
// 3D cephalometric measurements from named landmarks (planning/landmarks.h), the figures a
// surgeon reads at the planning meeting: the sagittal jaw relation (SNA, SNB, ANB), the planes'
// inclinations to the horizontal, the cant of the occlusal plane, midline deviations, the
// maxilla's yaw and the anterior facial heights.
//
// Frame. Landmarks are in the CT frame (LPS, mm). The measurements that refer to the head's
// orientation (the horizontal, the vertical, the transverse axis) are taken in an anatomical
// frame (engine/frames.h: x toward the patient's right, y anterior, z superior): the natural head
// position's when one is applied (AnatomicalFrame::source "nhp"), else the CT's own axes renamed
// ("ct"); every result says which. The others (angles between landmarks, distances) do not
// depend on the frame.
//
// Signs, one convention for every inclination: positive when the plane's anterior end lies
// inferior to its posterior end (clockwise in a lateral view with the face to the right). Cant and
// roll as engine/frames.h's roll: positive when the patient's left side is superior. Deviations:
// positive toward the patient's right. Yaw as frames.h's yaw: positive when the face turns toward
// the patient's left (the left side posterior).
//
// The midsagittal plane: through N and S, perpendicular to the frame's horizontal (it contains the
// frame's vertical).
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "planning/anatomical_frame.h"
#include "planning/landmarks.h"

namespace og::plan {

enum class CephUnit { kDegrees, kMillimetres };

/// "deg" or "mm".
std::string_view ceph_unit_text(CephUnit unit);

/// One measurement's definition.
struct CephDefinition {
  std::string_view id;          ///< short name, e.g. "SNA", "OccCant"
  std::string_view name;        ///< e.g. "Maxillary occlusal-plane cant"
  std::string_view definition;  ///< how it is computed, in words, with its sign
  CephUnit unit;
  std::vector<std::string_view> needs;  ///< the landmarks it uses
  bool frame_referenced;        ///< measured against the frame's horizontal / vertical / axes
};

/// The measurements, in report order: SNA, SNB, ANB, OccCant, OccPlane, PalPlane, FH, U1-MSP,
/// ANS-MSP, MaxYaw, N-ANS, ANS-Me.
const std::vector<CephDefinition>& cephalometric_definitions();

/// One measurement on one landmark set: its value, or what it needs.
struct CephValue {
  std::optional<double> value;  ///< degrees or mm (CephDefinition::unit)
  std::string missing;          ///< "needs B" / "needs Or-L, Po-R" when no value, or why it is undefined
};

/// Every definition's value on `landmarks` (CT frame), in cephalometric_definitions()' order.
/// Landmarks that are missing give CephValue::missing naming them; a degenerate configuration (S
/// and N on one vertical, coincident points) gives "undefined: ...".
std::vector<CephValue> measure_cephalometry(const LandmarkSet& landmarks, const AnatomicalFrame& frame);

/// One row of the before/after table.
struct CephRow {
  const CephDefinition* definition = nullptr;
  CephValue initial, planned;
  std::optional<double> change;  ///< planned - initial, when both exist
};

/// The table on the initial landmarks and on the planned ones (moved with their segments), both in
/// `frame`.
std::vector<CephRow> cephalometry_before_after(const LandmarkSet& initial, const LandmarkSet& planned,
                                               const AnatomicalFrame& frame);

/// "the natural head position (NHP)" or "the CT's axes": what frame_referenced rows used.
std::string ceph_frame_text(const AnatomicalFrame& frame);

/// The table as text (report.txt): a heading naming the frame, then one line per measurement:
/// id, initial, planned, change and unit, or what it needs.
std::string format_cephalometry(const std::vector<CephRow>& rows, const AnatomicalFrame& frame);

/// The table as JSON (case.json, `plan run --json`): {"frame": "nhp"|"ct", "measurements": [{"id",
/// "name", "unit", "definition", "needs", "frame_referenced", "initial", "planned", "change"
/// (numbers or null), "missing" (initial's, planned's: "" when measured)}]}.
nlohmann::json cephalometry_json(const std::vector<CephRow>& rows, const AnatomicalFrame& frame);

}  // namespace og::plan
