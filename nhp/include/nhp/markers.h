#pragma once
// Ceramic sphere markers (thesis §2.2-2.3): their centres in the photograph (pixels) and in the CT
// (CT frame, LPS mm), and the correspondence between the two sets without manual ordering.
//
// Pixel coordinates follow nhp/camera.h: pixel (0,0) covers [0,1) x [0,1), so its centre is
// (0.5, 0.5). The CT frame is DICOM LPS (engine/volume.h).
#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "engine/image.h"
#include "engine/volume.h"
#include "nhp/camera.h"

namespace og::nhp {

// ---------------------------------------------------------------------------------------------
// Photo markers

/// Parameters of the photo detector (bright, round blobs on skin).
struct PhotoMarkerParams {
  double min_radius_px = 4.0;         ///< smallest expected marker radius
  double max_radius_px = 40.0;        ///< largest expected marker radius (sets the top-hat size): a 4 mm sphere at 1 m is 29 px with the thesis's camera
  double min_contrast_gray = 25.0;    ///< threshold on the top-hat image (0..255 grey levels)
  double min_roundness = 0.75;        ///< sqrt(minor / major second moment), 1 = disc
  double min_fill = 0.6;              ///< thresholded area / area of the disc of the moment radius
  double max_residual_fraction = 0.2; ///< blobs whose disc fit misfits their silhouette by more (RMS, of the contrast) are not markers
};

/// One marker found in the photo.
struct PhotoMarker {
  Eigen::Vector2d centre_px{0, 0};    ///< sub-pixel centre: the fitted ellipse's (camera.h pixel convention)
  Eigen::Vector2d centroid_px{0, 0};  ///< the silhouette-weighted centroid (the fit's start)
  double radius_px = 0;               ///< geometric mean of the fitted ellipse's semi-axes
  Eigen::Vector2d semi_axes_px{0, 0}; ///< the fitted ellipse's semi-major and semi-minor axes
  double contrast_gray = 0;           ///< peak over the local background, grey levels
  double fit_residual_fraction = -1;  ///< RMS misfit of the silhouette, of the contrast (-1: placed by hand)
  double centre_sd_px = 0;            ///< the fit's centre SD per axis, sigma^2 (J^T J)^-1 (0: placed by hand)
  double score = 0;                   ///< 0..1: roundness * fill * contrast factor
};

/// Detects the markers of an RGBA8 photo: "whiteness" (min(R,G,B) - (max - min) / 2), white top-hat
/// (opening with a square wider than the largest marker, so large bright areas vanish), threshold,
/// 8-connected components filtered by area, roundness and fill; then per blob a silhouette-weighted
/// centroid of whiteness minus a background plane (fitted on a ring around the blob), iterated, and
/// from it a least-squares fit of the imaged disc (an ellipse: a sphere off the optical axis
/// projects to one) to the silhouette, whose centre is the marker's. Blobs whose fit misfits by
/// more than max_residual_fraction, or does not converge, are left out. Sorted by score, best first.
/// Throws og::ArgumentError on an empty image or inconsistent parameters.
std::vector<PhotoMarker> detect_photo_markers(const og::Image& photo, const PhotoMarkerParams& params = {});

// ---------------------------------------------------------------------------------------------
// CT markers

/// A sphere of known (or fitted) diameter located in the CT by least squares on the voxels around
/// it (fit_ct_marker). The model is the scanner's partial volume: a voxel's value is
///   v = (1 - f) * B + f * H,
/// f the fraction of the voxel's box inside the sphere (anisotropic voxels; n^3 sub-samples with a
/// smooth edge of the sub-sample's width, so that f is differentiable in the centre), H the
/// marker's value, B the value the voxel would have without the marker: the CT sampled (trilinear)
/// where the ray from the centre through the voxel leaves the partial-volume shell (radius +
/// 1.5 of the largest spacing), so that skin, air or bone beside the marker are its background.
/// Gauss-Newton (Levenberg-Marquardt damped) on the centre, H and, when the diameter is not given,
/// the radius.
struct CtSphereFit {
  Eigen::Vector3d centre_ct_mm{0, 0, 0};
  double radius_mm = 0;
  double marker_hu = 0;         ///< H
  double residual_hu = 0;       ///< RMS of v - model over the voxels the sphere touches
  double residual_fraction = 0; ///< residual_hu / (H - mean background)
  double centre_sd_mm = 0;      ///< per-axis RMS SD of the centre: sigma^2 (J^T J)^-1, sigma^2 from the residuals
  int iterations = 0;
  int voxels = 0;               ///< voxels the sphere touches
  std::string problem;          ///< why the fit is not used ("" = good)
  bool ok() const { return problem.empty(); }
};

/// Fits a sphere near `start_ct_mm` (diameter_mm > 0: known; 0: fitted too). Poor fits carry their
/// reason in `problem`: no convergence, a centre more than max_move_mm from the start, a residual
/// over max_residual_fraction of the contrast, a fitted diameter off the given range, too little
/// contrast. Throws og::ArgumentError on an invalid volume or non-finite arguments.
CtSphereFit fit_ct_marker(const og::Volume& ct, const Eigen::Vector3d& start_ct_mm, double diameter_mm = 0,
                          double max_move_mm = 1.0, double max_residual_fraction = 0.15);

/// The range a known marker diameter may be given in (`nhp solve/evaluate --marker-diameter-mm`,
/// the NHP panel's field); 0 there means "fit it".
inline constexpr double kMinKnownMarkerDiameterMm = 1.0, kMaxKnownMarkerDiameterMm = 20.0;

/// Parameters of the CT detector (small dense spheres on the skin).
struct CtMarkerParams {
  double threshold_hu = 1200.0;          ///< marker voxels are >= this (ceramic, partial volume included)
  double min_diameter_mm = 2.5;          ///< smallest expected sphere diameter
  double max_diameter_mm = 5.0;          ///< largest expected sphere diameter
  double min_roundness = 0.6;            ///< sqrt(smallest / largest principal variance)
  double min_fill = 0.5;                 ///< component volume / volume of the moment sphere (and its inverse)
  double weight_floor_hu = 200.0;        ///< centroid weights are max(0, HU - this): soft tissue weighs 0
  bool require_skin = true;              ///< keep only components with air within skin_distance_mm
  double air_hu = -200.0;                ///< "air" voxels are below this
  double skin_distance_mm = 2.0;         ///< how far beyond the sphere to look for air
  /// The markers' diameter when known (the thesis's ceramic spheres: one size per case), else 0:
  /// the sphere fit (fit_ct_marker) then fits the radius too. < 0: no fit (the weighted centroid).
  double sphere_diameter_mm = 0;
  double max_residual_fraction = 0.15;   ///< fits worse than this (of the contrast) are rejected
};

/// One marker found in the CT.
struct CtMarker {
  Eigen::Vector3d centre_ct_mm{0, 0, 0};   ///< the sphere fit's centre (else the weighted centroid), CT frame (LPS)
  Eigen::Vector3d centroid_ct_mm{0, 0, 0}; ///< intensity-weighted centroid (the fit's start)
  double fit_residual_fraction = -1;       ///< the fit's residual / contrast (-1: not fitted)
  double diameter_mm = 0;                  ///< the fit's diameter (0: not fitted)
  double centre_sd_mm = 0;                 ///< the fit's centre SD per axis (0: not fitted)
  Eigen::Vector3d outward_ct{0, 0, 0};     ///< unit vector toward the nearby air (0 when unknown)
  double volume_mm3 = 0;                   ///< thresholded component volume
  double score = 0;                        ///< 0..1: roundness * fill
};

/// Detects the markers of a CT: threshold, 26-connected components, filters on volume (from the
/// diameter range, with a factor 0.5..1.5 on the sphere volumes for partial volume), roundness and
/// fill, optionally air nearby (rejects teeth and bone); intensity-weighted centroid over the
/// component grown by two voxels (weights max(0, HU - weight_floor_hu)), mapped through
/// Volume::T_ct_ijk(); outward_ct points to the mean of the air voxels nearby. Sorted by score.
/// Throws og::ArgumentError on an invalid volume or parameters.
/// With a fit (params.sphere_diameter_mm >= 0), each candidate's centre is its sphere fit; a
/// candidate whose fit is poor is left out and, with `rejected`, listed there with its reason.
struct RejectedCtMarker {
  Eigen::Vector3d centroid_ct_mm{0, 0, 0};
  std::string reason;
};
std::vector<CtMarker> detect_ct_markers(const og::Volume& ct, const CtMarkerParams& params = {},
                                        std::vector<RejectedCtMarker>* rejected = nullptr);

// ---------------------------------------------------------------------------------------------
// Correspondence (correspondence.cpp)

/// Parameters of the automatic correspondence search.
struct CorrespondenceParams {
  double gate_px = 15.0;                 ///< a projected CT marker matches a photo marker within this
  int min_inliers = 4;                   ///< fewer matched pairs = no solution
  int max_ct_triples = 24;               ///< CT triples tried (best-conditioned, spread over markers)
  bool use_facing_prior = true;          ///< use CtMarker::outward_ct (when known): the face looks at the camera
  double ambiguity_rms_ratio = 2.0;      ///< second best with equal inliers and rms <= ratio * best + floor
  double ambiguity_rms_floor_px = 0.25;  ///< ... is ambiguous
};

/// A matched pair: index into the CT marker list and into the photo marker list.
struct MarkerPair {
  int ct = -1;
  int photo = -1;
  bool operator==(const MarkerPair&) const = default;
};

/// The result of matching CT markers to photo markers.
struct Correspondence {
  bool found = false;                            ///< false when no pose reached min_inliers
  std::vector<MarkerPair> pairs;                 ///< sorted by ct index
  Eigen::Matrix4d T_cam_ct = Eigen::Matrix4d::Identity();  ///< maps CT-frame mm into the camera frame
  double rms_px = 0;                             ///< reprojection RMS over the pairs (undistorted pixels)
  int second_inliers = 0;                        ///< pairs of the best different assignment
  double second_rms_px = 0;                      ///< its RMS (0 when none)
  bool ambiguous = false;                        ///< the second best is about as good: ask the user
  std::size_t hypotheses = 0;                    ///< poses scored
};

/// Finds the assignment automatically. Search: up to max_ct_triples CT triples (largest area
/// first, each marker in a bounded number of them), each against every ordered photo triple whose
/// image orientation agrees with the facing prior; P3P (cv::solveP3P) gives up to 4 poses each; a
/// pose whose mean outward normal faces away from the camera is dropped; every pose projects all CT
/// markers and matches them greedily (nearest first) within gate_px. The best distinct assignments
/// are refined with cv::solvePnP on their pairs and re-matched; best and second best are reported.
/// At most 24 * 3 * C(m,3) P3P solves (~12k, 29k poses for n = 10, m = 11). The search stops
/// after 6 CT triples once one assignment pairs min(n, m) - 1 markers within 2 px RMS and no other
/// assignment comes within 2 pairs of it (a near tie, e.g. a symmetric layout, searches on, so
/// `ambiguous` is never lost): 55 ms on the sample's photograph instead of 209 ms.
/// Needs >= 4 CT and >= 4 photo markers (else ArgumentError); camera fields checked here.
Correspondence match_markers(const std::vector<CtMarker>& ct, const std::vector<PhotoMarker>& photo,
                             const CameraModel& camera, const CorrespondenceParams& params = {});

/// Manual override: the pose from an explicit pairing (>= 4 pairs, indices in range, no index used
/// twice; else ArgumentError), by cv::solvePnP (EPnP, then iterative refinement).
Correspondence match_markers_manual(const std::vector<CtMarker>& ct, const std::vector<PhotoMarker>& photo,
                                    const CameraModel& camera, const std::vector<MarkerPair>& pairs);

}  // namespace og::nhp
