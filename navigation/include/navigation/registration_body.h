#pragma once
// The registration body (thesis §3-4): its fiducial spheres are measured once, preoperatively, in
// the frame of the tracking marker fixed to it (p_marker = T_tracker_marker^-1 T_tracker_probe tip),
// saved, and reused in theatre without probing again; registering the CT fiducials onto them gives
// T_ct_maxR directly (eq. 12). File: JSON
//   {"format":"orthoguide-registration-body","version":1,"marker_tool":"body","probe_tool":"probe",
//    "tip_probe_mm":[x,y,z],"fiducials":[{"name":"F1","x":..,"y":..,"z":..,"rms_mm":..,"frames":N}]}
#include <Eigen/Geometry>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "navigation/tracker_sample.h"

namespace og::nav {

/// The "format" value of a registration-body file.
inline constexpr std::string_view kRegistrationBodyFormat = "orthoguide-registration-body";
/// The version this program writes and the newest it reads.
inline constexpr int kRegistrationBodyVersion = 1;

/// One fiducial of the body, in the marker frame.
struct BodyFiducial {
  /// Fiducial name (paired by name with the CT fiducials).
  std::string name;
  /// Mean position in the marker frame, mm.
  Eigen::Vector3d p_marker_mm = Eigen::Vector3d::Zero();
  /// RMS distance of the per-frame positions from the mean, mm.
  double rms_mm = 0.0;
  /// Number of frames averaged.
  std::size_t frames = 0;
};

/// A measured registration body: the marker tool and its fiducials in the marker frame.
struct RegistrationBody {
  /// Tool name of the marker fixed to the body.
  std::string marker_tool;
  /// Tool name of the probe that measured it.
  std::string probe_tool;
  /// The probe tip used, in the probe frame, mm.
  Eigen::Vector3d tip_probe_mm = Eigen::Vector3d::Zero();
  /// The fiducials, unique names, in measurement order.
  std::vector<BodyFiducial> fiducials;
};

/// Acceptance limits of one fiducial measurement.
struct FiducialMeasureOptions {
  /// Fewest paired frames accepted.
  std::size_t min_frames = 10;
  /// Largest RMS spread accepted, mm.
  double max_spread_mm = 0.5;
};

/// Measures fiducial `name` from `samples` of a probe (tip `tip_probe_mm` in the probe frame)
/// resting on it while the body's marker is seen: every device frame in which both `probe_tool`
/// and `marker_tool` are Ok gives p = T_tracker_marker^-1 T_tracker_probe tip; the result is their
/// mean, RMS spread and count. Throws og::ArgumentError naming the fiducial and the figure when
/// fewer than options.min_frames frames pair up, the spread exceeds options.max_spread_mm, the
/// tool names are empty or equal, or the tip / options are not finite and positive.
BodyFiducial measure_body_fiducial(const std::vector<TrackerSample>& samples, std::string_view marker_tool,
                                   std::string_view probe_tool, const Eigen::Vector3d& tip_probe_mm,
                                   const std::string& name, const FiducialMeasureOptions& options = {});

/// Writes `body` to `path` atomically. Throws og::ArgumentError for an empty tool name, no
/// fiducials, empty or duplicate fiducial names or non-finite numbers; og::IoError on write failure.
void write_registration_body(const std::string& path, const RegistrationBody& body);

/// Reads a registration-body file strictly. Throws og::IoError(path, problem) naming the field:
/// not JSON, wrong format, newer version, missing / wrongly typed / unknown / non-finite fields,
/// empty names, duplicate fiducial names, no fiducials.
RegistrationBody read_registration_body(const std::string& path);

}  // namespace og::nav
