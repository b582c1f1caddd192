#pragma once
// Paired-point rigid registration (Arun/Umeyama, reflection-safe), leave-one-out for outlier
// fiducials, the Fitzpatrick-West (1998) target registration error prediction, and pivot
// calibration of a tracked probe tip. Units mm; T_to_from maps points of `from` into `to`.
#include <Eigen/Geometry>
#include <cstddef>
#include <string>
#include <vector>

#include "engine/error.h"
#include "navigation/fiducials.h"

namespace og::nav {

/// A rigid (rotation + translation, no scale) fit of tracker-frame fiducials onto CT-frame ones.
struct Registration {
  /// Maps tracker-frame points into the CT frame; its linear part is a proper rotation (det +1).
  Eigen::Isometry3d T_ct_tracker = Eigen::Isometry3d::Identity();
  /// Fiducial registration error: RMS over the pairs used of |T_ct_tracker * moving - fixed|, mm.
  double fre_rms_mm = 0.0;
  /// |T_ct_tracker * moving_i - fixed_i| for every input pair i, excluded pair included, mm.
  std::vector<double> residual_mm;
  /// Index of the used pair with the largest residual (the exclusion candidate).
  std::size_t worst_index = 0;
  /// Index of the pair left out of the fit, or npos when all pairs were used.
  std::size_t excluded_index = npos;
  /// "No pair excluded".
  static constexpr std::size_t npos = static_cast<std::size_t>(-1);
};

/// Least-squares rigid fit T_ct_tracker minimising sum |T * moving_tracker_mm[i] - fixed_ct_mm[i]|^2
/// (SVD of the cross-covariance, det-corrected so mirrored data still yields a rotation).
/// Throws og::ArgumentError for fewer than 3 pairs, different sizes, non-finite coordinates, or
/// coincident/collinear points in either set (second singular value of the centred points below
/// 1e-6 of the first, or the first below 1e-9 of the coordinates' magnitude).
Registration register_points(const std::vector<Eigen::Vector3d>& fixed_ct_mm,
                             const std::vector<Eigen::Vector3d>& moving_tracker_mm);

/// register_points() without pair `excluded_index`; residual_mm still has one entry per input pair
/// (the excluded one measured with the new transform), fre_rms_mm and worst_index cover the pairs
/// used. Throws og::ArgumentError when the index is out of range or the rest is degenerate.
Registration register_points_excluding(const std::vector<Eigen::Vector3d>& fixed_ct_mm,
                                       const std::vector<Eigen::Vector3d>& moving_tracker_mm,
                                       std::size_t excluded_index);

/// Expected RMS target registration error, mm, at `target` (same frame as `fiducials`) for
/// isotropic fiducial localisation error of 3D RMS fle_rms_mm (Fitzpatrick, West & Maurer 1998):
/// TRE^2 = FLE^2/N (1 + 1/3 sum_k d_k^2/f_k^2), d_k the target's distance from principal axis k of
/// the fiducials, f_k the fiducials' RMS distance from that axis. Throws og::ArgumentError for
/// fewer than 3 fiducials, non-finite input, negative FLE, or collinear fiducials.
double predicted_tre_mm(const std::vector<Eigen::Vector3d>& fiducials, double fle_rms_mm,
                        const Eigen::Vector3d& target);

/// A registration of named fiducials, paired by name (register_named).
struct NamedRegistration {
  /// The fit over the pairs, in the fixed list's order (T_ct_tracker maps the moving frame into
  /// the CT frame: the tracker, or a registration body's marker); excluded_index is set when a
  /// fiducial was left out.
  Registration fit;
  /// The fiducial names, in the fixed list's order (fit.residual_mm[i] is names[i]'s).
  std::vector<std::string> names;
  /// The CT positions of the fiducials the fit used (the TRE prediction's fiducials).
  std::vector<Eigen::Vector3d> used_ct_mm;
  /// FLE estimated from the FRE (Fitzpatrick, West & Maurer 1998: <FRE^2> = (1 - 2/N) FLE^2, so
  /// FLE = FRE sqrt(N / (N - 2)), N the fiducials used), mm.
  double fle_rms_mm = 0;
  /// The name of the excluded fiducial, "" when all were used.
  std::string excluded;

  /// The fiducials used.
  std::size_t used() const { return used_ct_mm.size(); }
  /// predicted_tre_mm() at `target_ct_mm` with the estimated FLE (og::ArgumentError as there).
  double predicted_tre_mm(const Eigen::Vector3d& target_ct_mm) const;
};

/// The two lists of register_named() do not hold the same names.
class FiducialMismatch : public ArgumentError {
 public:
  using ArgumentError::ArgumentError;
};

/// Pairs `fixed_ct` and `moving` by name and registers moving onto fixed, leaving `exclude` out
/// of the fit ("" = use all). Throws FiducialMismatch when a name of one list is missing in the
/// other ("fiducials do not match <fixed_label>: missing here: A, B; not in <fixed_label>: C":
/// "here" is the moving list); og::ArgumentError when `exclude` names no fiducial, when fewer than 3 fiducials would
/// be used (N = 3 is accepted: FLE is then FRE sqrt(3)), or as register_points() does.
NamedRegistration register_named(const std::vector<NamedPoint>& fixed_ct, const std::vector<NamedPoint>& moving,
                                 const std::string& exclude = "", const std::string& fixed_label = "the CT fiducials");

/// Result of a pivot calibration.
struct PivotResult {
  /// The tip in the probe frame, mm.
  Eigen::Vector3d tip_probe_mm = Eigen::Vector3d::Zero();
  /// The fixed pivot point in the tracker frame, mm.
  Eigen::Vector3d pivot_tracker_mm = Eigen::Vector3d::Zero();
  /// RMS over the poses of |T_tracker_probe_i * tip - pivot|, mm.
  double rms_mm = 0.0;
  /// |T_tracker_probe_i * tip - pivot| for every pose i, mm.
  std::vector<double> residual_mm;
};

/// Least-squares pivot calibration: solves [R_i  -I] [tip_probe; pivot_tracker] = -t_i over all
/// poses T_tracker_probe_i = (R_i, t_i) of a probe whose tip rests in a fixed divot.
/// Throws og::ArgumentError for fewer than 3 poses, non-finite poses, or rotations that do not
/// span (smallest singular value of the stacked system below 1e-2 of the largest, roughly under
/// 1 degree RMS of rotation about some axis).
PivotResult pivot_calibration(const std::vector<Eigen::Isometry3d>& T_tracker_probe);

}  // namespace og::nav
