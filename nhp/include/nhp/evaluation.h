#pragma once
// The phantom evaluation of the NHP method (thesis §2.4-2.6, Results §2, Tables 1 and 2): the phantom
// frame from the four sphere markers on the acrylic base, the roll/pitch/yaw error between the
// phantom frame after NHP reorientation and the CT frame, per-series statistics and the
// session/observer comparisons, as a struct, a text table, JSON and a PNG plot.
//
// Frames: the CT frame is DICOM LPS (x patient left, y posterior, z superior, mm). Angles are
// expressed in the anatomical frame (x toward the patient's right, y anterior, z superior), which is
// the CT frame with x and y negated. R = Rz(yaw) Rx(pitch) Ry(roll): roll about the anterior axis,
// pitch about the right axis, yaw about the superior axis, right-handed, applied roll first. This
// is the convention of nhp_frame.h; roll_pitch_yaw_deg() here is a separate implementation of it.
#include "nhp/nhp_frame.h"
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "engine/stats.h"

namespace og::nhp {

/// Roll, pitch and yaw in degrees: nhp_frame.h's HeadAngles (one convention for the whole module).
using RollPitchYaw = HeadAngles;

/// Decomposes a rotation (anatomical frame) as R = Rz(yaw) Rx(pitch) Ry(roll), pitch in [-90, 90].
/// Throws og::ArgumentError when R is not a rotation (|R^T R - I| or |det R - 1| > 1e-6).
RollPitchYaw roll_pitch_yaw_deg(const Eigen::Matrix3d& R_anat);
/// The rotation Rz(yaw) Rx(pitch) Ry(roll) (anatomical frame).
Eigen::Matrix3d rotation_from_roll_pitch_yaw(const RollPitchYaw& angles);

/// The phantom's frame in the CT frame from the four base markers m0..m3 (CT frame, mm): origin m0,
/// x along m0 -> m1, y toward m2 orthogonalised against x (Gram-Schmidt), z = x cross y. m3 only
/// checks the base: its distance from the m0-m1-m2 plane is reported. Label the markers so that in
/// the ideal (virtual) NHP the phantom axes are the anatomical axes (x toward the patient's right,
/// y anterior, z superior); m0 -> m1 -> m2 must then turn counter-clockwise seen from above.
struct PhantomFrame {
  Eigen::Isometry3d T_ct_phantom = Eigen::Isometry3d::Identity();  ///< phantom -> CT
  double m3_off_plane_mm = 0;  ///< signed distance of m3 from the base plane along z
};

/// Builds the phantom frame. Throws og::ArgumentError when a marker is not finite, m1 coincides with
/// m0 or m2 lies on the m0-m1 line (within 1e-9 of the base size).
PhantomFrame phantom_frame(const std::array<Eigen::Vector3d, 4>& markers_ct_mm);

/// The error of one NHP reorientation: `R_nhp_ct` maps CT (LPS) coordinates into the NHP frame (x
/// right, y anterior, z superior), as nhp_frame.h's R_nhp_ct(). The phantom's axes after
/// reorientation, R_nhp_ct * R_ct_phantom, are decomposed: zero when they are the NHP axes. For a
/// phantom whose axes are the CT's anatomical axes (R_ct_phantom = diag(-1, -1, 1)) this is
/// nhp_frame.h's nhp_angles().
RollPitchYaw phantom_error_deg(const Eigen::Matrix3d& R_nhp_ct, const PhantomFrame& phantom);

/// One series of photographs (a session of an observer): each photo's error.
struct ErrorSeries {
  std::string name;                   ///< e.g. "observer 1, session 1"
  std::vector<RollPitchYaw> errors;   ///< one per photograph, degrees
};

/// The values of one axis (0 roll, 1 pitch, 2 yaw) of a series.
std::vector<double> axis_values(const ErrorSeries& series, int axis);

/// Summary of one axis of a series.
struct AxisSummary {
  double mean_deg = 0, sd_deg = 0;  ///< mean and sample SD (n - 1)
  stats::TTest vs_zero;                     ///< one-sample t-test against 0
};

/// Summary of a series: roll, pitch, yaw.
struct SeriesSummary {
  std::string name;
  size_t n = 0;
  std::array<AxisSummary, 3> axes;  ///< roll, pitch, yaw
};

/// How two series are compared.
enum class Comparison { Paired, Student, Welch };

/// A comparison of two series per axis.
struct SeriesComparison {
  std::string a, b;               ///< the series' names
  Comparison test = Comparison::Paired;
  std::array<stats::TTest, 3> axes;      ///< roll, pitch, yaw (mean_difference = a - b)
};

/// The whole evaluation.
struct PhantomEvaluation {
  std::vector<SeriesSummary> series;
  std::vector<SeriesComparison> comparisons;
  double alpha = 0.05;  ///< significance level for the table's "*" marks
};

/// A comparison to run: series indices and the test.
struct ComparisonRequest {
  size_t a = 0, b = 0;
  Comparison test = Comparison::Paired;
};

/// Summarises one series. Throws og::ArgumentError when it has fewer than 2 photos.
SeriesSummary summarize(const ErrorSeries& series);
/// Compares two series with `test`. Throws og::ArgumentError (Paired: sizes differ; fewer than 2 photos).
SeriesComparison compare(const ErrorSeries& a, const ErrorSeries& b, Comparison test);
/// Summarises every series and runs the requested comparisons (indices checked: og::ArgumentError).
PhantomEvaluation evaluate_phantom(const std::vector<ErrorSeries>& series,
                                   const std::vector<ComparisonRequest>& comparisons, double alpha = 0.05);

/// Plain-text table: per series mean ± SD, t, df, p per axis; then each comparison.
std::string format_evaluation_table(const PhantomEvaluation& evaluation);
/// JSON text of the evaluation (keys: alpha, series[{name, n, roll|pitch|yaw: {mean_deg, sd_deg,
/// t, df, p}}], comparisons[{a, b, test, roll|pitch|yaw: {t, df, p, mean_difference_deg}}]).
std::string evaluation_json(const PhantomEvaluation& evaluation);

/// The plot's font (Debian fonts-dejavu-core).
inline constexpr const char* kErrorPlotFontPath = "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf";
/// Plot size (pixels) and panel layout, for tests: panel i spans rows [top, bottom) of the image.
inline constexpr int kErrorPlotWidth_px = 1200;
inline constexpr int kErrorPlotHeight_px = 900;
/// The rows [top, bottom) of panel `i` (0 roll, 1 pitch, 2 yaw).
std::array<int, 2> error_plot_panel_rows(int i);

/// Writes a PNG (1200 x 900 px) with three panels (roll, pitch, yaw): each photo's error as a dot
/// (series side by side, one colour each), each series' mean as a line with its ±SD band, the zero
/// line, the y axis in degrees with tick labels. Text uses `font_path` (DejaVuSans); throws
/// og::IoError naming the font file when it is missing, og::IoError when the PNG cannot be
/// written, og::ArgumentError when there is no photo.
void write_error_plot(const std::vector<ErrorSeries>& series, const std::string& png_path,
                      const std::string& font_path = kErrorPlotFontPath);

}  // namespace og::nhp
