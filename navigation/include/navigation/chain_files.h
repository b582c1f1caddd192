#pragma once
// The files of the guidance workflow, each with its one reader and its one writer: the
// registration result (`orthoguide register --out`, Navigate mode: "T_ct_tracker" for probed
// fiducials, or "T_ct_maxR" + "marker_tool" for a registration body), the chain calibration
// ("orthoguide-chain-calibration" v1: T_ct_maxR, T_maxR_head, T_head_maxPi), the probe tip of a
// pivot calibration ("orthoguide-pivot" v1) and Navigate mode's settings (navigate.json). Readers
// are strict: every error is og::IoError(file, "<key>: <problem>"). (The "name,x,y,z" fiducial CSV
// reader is navigation/fiducials.h; the registration body's file is registration_body.h.)
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "navigation/registration.h"
#include "navigation/transform_chain.h"

namespace og::nav {

/// The "format" value of a chain-calibration file.
inline constexpr std::string_view kChainCalibrationFormat = "orthoguide-chain-calibration";
/// The version written and the newest read.
inline constexpr int kChainCalibrationVersion = 1;
/// The "format" value `orthoguide register --out` writes (optional when reading).
inline constexpr std::string_view kRegistrationResultFormat = "orthoguide-registration";

/// One fiducial's residual as the registration reported it (kept for display).
struct RegistrationResidual {
  /// Fiducial name.
  std::string name;
  /// |T * moving - fixed|, mm.
  double residual_mm = 0.0;
  /// Whether the fit used it (false for the excluded one).
  bool used = true;
};

/// A target point and the TRE predicted there (informational: written, not read back).
struct RegistrationTarget {
  std::string name;
  Eigen::Vector3d p_ct_mm = Eigen::Vector3d::Zero();
  double predicted_tre_mm = 0.0;
};

/// A registration result: exactly one of the two transforms is set.
struct RegistrationResult {
  /// CT from tracker (fiducials probed in the tracker frame).
  std::optional<Eigen::Isometry3d> T_ct_tracker;
  /// CT from the registration-body marker (fiducials in the marker frame).
  std::optional<Eigen::Isometry3d> T_ct_maxR;
  /// The registration body's marker tool ("" when not given).
  std::string marker_tool;
  /// The fit's FRE (RMS), mm, when the file has it.
  std::optional<double> fre_rms_mm;
  /// Per-fiducial residuals, in the file's order (may be empty).
  std::vector<RegistrationResidual> residuals;
  // Written for people and logs, not read back:
  std::optional<double> fle_rms_mm_estimate;  ///< FLE estimated from the FRE (NamedRegistration)
  std::string excluded;                       ///< the fiducial left out ("" = none)
  std::string worst;                          ///< the used fiducial with the largest residual
  std::string ct_fiducials_file;              ///< where the CT fiducials came from
  std::string moving_file;                    ///< where the other side came from (tracker CSV, body file)
  std::vector<RegistrationTarget> targets;    ///< predicted TRE at targets
};

/// The result of `reg`: T_ct_maxR (with `marker_tool`) when `marker_frame`, else T_ct_tracker;
/// FRE, residuals (used flags), FLE estimate, excluded and worst fiducial from the fit.
RegistrationResult registration_result_of(const NamedRegistration& reg, bool marker_frame, const std::string& marker_tool = "");
/// The file text (pretty JSON, trailing newline): format, version, the transform, marker_tool,
/// fre_rms_mm, residuals, then the informational keys (fiducials_used, excluded, worst,
/// worst_residual_mm, fle_rms_mm_estimate, ct_fiducials, tracker_fiducials | body, targets).
/// Throws og::ArgumentError unless exactly one transform is set and it is finite.
std::string format_registration_result(const RegistrationResult& r);
/// Writes format_registration_result(r) atomically. Throws og::ArgumentError / og::IoError.
void write_registration_result(const std::string& path, const RegistrationResult& r);

/// Parses registration JSON text; `source_name` (a file name) prefixes every error. Known keys are
/// checked strictly (transforms: 4 rows of 4 finite numbers, rigid with det +1, last row 0 0 0 1;
/// exactly one of T_ct_tracker / T_ct_maxR; format, if present, "orthoguide-registration"; version,
/// if present, 1; fre_rms_mm finite >= 0; residuals [{name, residual_mm, used?}]; marker_tool a
/// string). Other keys (the CLI's informational ones) are ignored. Throws og::IoError.
RegistrationResult parse_registration_result(const std::string& text, const std::string& source_name);
/// Reads and parses `path` (errors name it). Throws og::IoError.
RegistrationResult read_registration_result(const std::string& path);

/// Parses chain-calibration JSON text strictly: exactly the keys format, version, T_ct_maxR,
/// T_maxR_head, T_head_maxPi, each transform rigid and finite. Throws og::IoError(source_name, ...).
ChainCalibration parse_chain_calibration(const std::string& text, const std::string& source_name);
/// Reads and parses `path`. Throws og::IoError.
ChainCalibration read_chain_calibration(const std::string& path);
/// The file text for `c` (pretty JSON, trailing newline). Throws og::ArgumentError when a transform
/// is not finite.
std::string format_chain_calibration(const ChainCalibration& c);
/// Writes format_chain_calibration(c) to `path` atomically (engine/file_io.h). Throws
/// og::ArgumentError / og::IoError.
void write_chain_calibration(const std::string& path, const ChainCalibration& c);

/// A probe tip from `orthoguide pivot --out` ({"format":"orthoguide-pivot","version":1,"tool",
/// "tip_probe_mm":[x,y,z], ...}).
struct ProbeTip {
  /// The probe's tool name.
  std::string tool;
  /// The tip in the probe frame, mm.
  Eigen::Vector3d tip_probe_mm = Eigen::Vector3d::Zero();
};
/// Parses a pivot file's text (the other keys are the writer's informational ones, ignored).
/// Throws og::IoError(source_name, "<key>: ...").
ProbeTip parse_probe_tip(const std::string& text, const std::string& source_name);
/// Reads and parses `path`. Throws og::IoError.
ProbeTip read_probe_tip(const std::string& path);
/// Reads `path` and checks that its tip was calibrated for `tool`. Throws og::IoError naming both
/// tools otherwise.
ProbeTip read_probe_tip_for(const std::string& path, const std::string& tool);
/// The pivot file of a calibration of `tool` from `poses` poses of `recording`: format, version,
/// recording, tool, poses, tip_probe_mm, pivot_tracker_mm, rms_mm, max_residual_mm (pretty JSON).
/// Throws og::ArgumentError for an empty tool name or non-finite figures.
std::string format_probe_tip(const std::string& tool, const PivotResult& pivot, std::size_t poses, const std::string& recording);
/// Writes format_probe_tip(...) to `path` atomically. Throws og::ArgumentError / og::IoError.
void write_probe_tip(const std::string& path, const std::string& tool, const PivotResult& pivot, std::size_t poses,
                     const std::string& recording);

/// Navigate mode's remembered setup (navigate.json: {"source": "...", "tools": "..."}).
struct NavSettings {
  std::optional<std::string> source;  ///< a --source text (parse_source_spec), when remembered
  std::optional<std::string> tools;   ///< tool names, comma-separated, when remembered
};
/// Parses the settings text strictly: an object whose keys are "source" and / or "tools", strings.
/// Throws og::IoError(source_name, "<key>: <problem>") (not JSON, not an object, unknown key,
/// wrong type).
NavSettings parse_nav_settings(const std::string& text, const std::string& source_name);
/// The settings file text (pretty JSON, trailing newline).
std::string format_nav_settings(const NavSettings& s);

}  // namespace og::nav
