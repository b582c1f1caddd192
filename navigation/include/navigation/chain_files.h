#pragma once
// The files the guide reads: the registration result (`orthoguide register --out`: "T_ct_tracker"
// for probed fiducials, or "T_ct_maxR" + "marker_tool" for a registration body) and the chain
// calibration ("orthoguide-chain-calibration" v1: T_ct_maxR, T_maxR_head, T_head_maxPi). One strict
// reader for the app and the CLI: every error is og::IoError(file, "<key>: <problem>"). (The
// "name,x,y,z" fiducial CSV reader is navigation/fiducials.h.)
#include <Eigen/Geometry>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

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
};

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
/// Parses a pivot file's text (other keys ignored). Throws og::IoError(source_name, "<key>: ...").
ProbeTip parse_probe_tip(const std::string& text, const std::string& source_name);
/// Reads and parses `path`. Throws og::IoError.
ProbeTip read_probe_tip(const std::string& path);

}  // namespace og::nav
