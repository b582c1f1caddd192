// The thesis's accuracy experiments in simulation (header comment of experiments.h).
#include "navigation/experiments.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <random>
#include <string>

#include "engine/frames.h"
#include "engine/error.h"
#include "navigation/guidance_session.h"
#include "navigation/registration.h"

namespace og::nav {
namespace {

using Eigen::Isometry3d;
using Eigen::Vector3d;
using Rng = std::mt19937_64;


/// A planar 4-marker array (88 mm span, like NDI's passive tools), tool frame, mm.
const std::vector<Vector3d>& array_geometry() {
  static const std::vector<Vector3d> g{{0, 0, 0}, {0, 28.6, 41.0}, {0, 0, 88.0}, {0, -44.3, 40.5}};
  return g;
}
const Vector3d kProbeTip_probe_mm{0, 0, -150.0};

/// The fixed scene of one experiment (CT frame).
struct Scene {
  Vector3d arch_centre_ct_mm{0, -40, -30};
  Isometry3d T_ct_maxM = Isometry3d::Identity();  ///< maxilla array (rigid with the maxilla), at init
  Isometry3d T_ct_head = Isometry3d::Identity();  ///< head array (articulator upper member)
  Isometry3d T_tracker_ct = Isometry3d::Identity();
  Eigen::Matrix3d R_tracker_probe = Eigen::Matrix3d::Identity();
  std::vector<Vector3d> registration_ct_mm;  ///< registration-body fiducials
};

Scene make_scene() {
  Scene s;
  const Vector3d c = s.arch_centre_ct_mm;
  s.T_ct_maxM.translation() = c + Vector3d(0, -80, 0);
  s.T_ct_head = Isometry3d(Eigen::AngleAxisd(0.2, Vector3d::UnitX()));
  s.T_ct_head.translation() = c + Vector3d(0, -40, 90);
  s.T_tracker_ct = Isometry3d(Eigen::AngleAxisd(0.3, Vector3d(1, 1, 0).normalized()));
  s.T_tracker_ct.translation() = Vector3d(30, -50, -1200);
  s.R_tracker_probe = Eigen::AngleAxisd(2.5, Vector3d(1, 0.2, 0).normalized()).toRotationMatrix();
  s.registration_ct_mm = {c + Vector3d(35, -20, 10),  c + Vector3d(-35, -20, 10), c + Vector3d(30, -50, -10),
                          c + Vector3d(-30, -50, -10), c + Vector3d(15, -60, 20),  c + Vector3d(-15, -60, 20)};
  return s;
}

/// Points on the dental arch (CT frame): evenly from -70 to +70 degrees, radius 25 mm, heights varied.
std::vector<Vector3d> arch_points(const Scene& s, int n, double height_mm) {
  std::vector<Vector3d> p;
  for (int i = 0; i < n; ++i) {
    const double th = deg_to_rad(n == 1 ? 0.0 : -70.0 + 140.0 * i / (n - 1));
    p.push_back(s.arch_centre_ct_mm + Vector3d(25 * std::sin(th), -25 * std::cos(th), (i % 2 ? height_mm : -height_mm)));
  }
  return p;
}

Vector3d gaussian3(Rng& rng, double sd) {
  std::normal_distribution<double> n(0.0, 1.0);
  const double a = n(rng), b = n(rng), c = n(rng);
  return sd * Vector3d(a, b, c);
}

/// The camera of one surgery (header comment): per-frame noise on every marker centre and, in the
/// realistic model, a systematic distortion field fixed for the surgery.
class Tracker {
 public:
  /// The field is drawn about `centre_tracker_mm` (the scene's centre, tracker frame).
  Tracker(const NoiseModel& nm, const Vector3d& centre_tracker_mm, Rng& rng) : nm_(nm) {
    if (nm.tracker != TrackerModel::Realistic || nm.systematic_rms_mm == 0) return;
    std::uniform_real_distribution<double> u(-0.5 * kCube_mm, 0.5 * kCube_mm);
    for (auto& b : bumps_) {
      const double x = u(rng), y = u(rng), z = u(rng);
      b.centre = centre_tracker_mm + Vector3d(x, y, z);
      b.amplitude = gaussian3(rng, 1.0);
    }
    // Scaled to the stated RMS over the working volume (the centres of a 10 x 10 x 10 grid of cells).
    scale_ = 1;
    double sq = 0;
    int n = 0;
    for (int i = 0; i < 10; ++i)
      for (int j = 0; j < 10; ++j)
        for (int k = 0; k < 10; ++k, ++n)
          sq += distortion(centre_tracker_mm + kCube_mm * (Vector3d(i, j, k) / 10.0 - Vector3d::Constant(0.45))).squaredNorm();
    scale_ = nm.systematic_rms_mm / std::sqrt(sq / n);
  }

  /// The systematic error at a point (tracker frame, mm).
  Vector3d distortion(const Vector3d& x_tracker_mm) const {
    if (scale_ == 0) return Vector3d::Zero();
    Vector3d d = Vector3d::Zero();
    for (const auto& b : bumps_) d += b.amplitude * std::exp(-(x_tracker_mm - b.centre).squaredNorm() / (2 * kSigma_mm * kSigma_mm));
    return scale_ * d;
  }

  /// The tool pose the camera reports in one frame: the rigid fit of its markers as seen.
  Isometry3d observe(const Isometry3d& T_tracker_tool, Rng& rng) const {
    const double f = per_frame_rms_mm();
    if (f == 0 && scale_ == 0) return T_tracker_tool;
    std::vector<Vector3d> seen;
    for (const auto& m : array_geometry()) {
      const Vector3d x = T_tracker_tool * m;
      seen.push_back(x + distortion(x) + (f > 0 ? gaussian3(rng, f / std::sqrt(3.0)) : Vector3d::Zero()));
    }
    return register_points(seen, array_geometry()).T_ct_tracker;
  }

  double per_frame_rms_mm() const { return nm_.tracker == TrackerModel::WorstCase ? nm_.tracker_marker_rms_mm : nm_.jitter_rms_mm; }
  const NoiseModel& noise() const { return nm_; }

  static constexpr double kCube_mm = 500;   ///< the working volume about the scene
  static constexpr double kSigma_mm = 150;  ///< the bumps' width: smooth over the volume

 private:
  struct Bump {
    Vector3d centre = Vector3d::Zero(), amplitude = Vector3d::Zero();
  };
  NoiseModel nm_;
  std::array<Bump, 4> bumps_{};
  double scale_ = 0;  ///< 0: no systematic field
};

/// A point touched with the probe (tracker frame): the tip of the tracked probe averaged over the
/// hold, plus one pointing error of 3D RMS pointing_rms_mm (the hand does not move during it).
Vector3d probed(const Scene& s, const Tracker& cam, const Vector3d& x_tracker_mm, double pointing_rms_mm, Rng& rng) {
  Isometry3d T_tracker_probe = Isometry3d::Identity();
  T_tracker_probe.linear() = s.R_tracker_probe;
  T_tracker_probe.translation() = x_tracker_mm - s.R_tracker_probe * kProbeTip_probe_mm;
  const int n = cam.noise().hold_frames();
  Vector3d tip = Vector3d::Zero();
  for (int f = 0; f < n; ++f) tip += cam.observe(T_tracker_probe, rng) * kProbeTip_probe_mm;
  tip /= n;
  return pointing_rms_mm > 0 ? Vector3d(tip + gaussian3(rng, pointing_rms_mm / std::sqrt(3.0))) : tip;
}

/// A fiducial's centroid in the CT: uniform within a voxel per axis.
Vector3d ct_located(const Vector3d& p_ct_mm, const NoiseModel& nm, Rng& rng) {
  if (nm.ct_voxel_mm == 0) return p_ct_mm;
  std::uniform_real_distribution<double> u(-0.5 * nm.ct_voxel_mm, 0.5 * nm.ct_voxel_mm);
  const double a = u(rng), b = u(rng), c = u(rng);
  return p_ct_mm + Vector3d(a, b, c);
}

/// A rigid move about `centre`: rotation vector r (rad), then translation t.
Isometry3d move_about(const Vector3d& centre, const Vector3d& r_rad, const Vector3d& t_mm) {
  Isometry3d R = Isometry3d::Identity();
  if (r_rad.norm() > 0) R.linear() = Eigen::AngleAxisd(r_rad.norm(), r_rad.normalized()).toRotationMatrix();
  Isometry3d T = Isometry3d::Identity();
  T.translation() = centre + t_mm;
  Isometry3d back = Isometry3d::Identity();
  back.translation() = -centre;
  return T * R * back;
}

/// The guide of one experiment: the guidance session that Navigate mode and `orthoguide guide`
/// run, fed with simulated tracker frames (head reference and maxilla marker of one device frame,
/// The guide of one experiment: the guidance session that Navigate mode and `orthoguide guide`
/// run, fed with simulated tracker frames (head reference and maxilla marker of one device frame,
/// at the model's frame rate). Captures and measurements use the session's hold-still averaging
/// over the model's window (0: one frame, as the thesis's system took them).
class SimulatedGuide {
 public:
  /// Navigates `points` (CT frame, initial positions) of a maxilla planned to move by T_plan_init;
  /// the CT axes are taken as the anatomical frame (the experiment reports errors on them).
  SimulatedGuide(const std::vector<Vector3d>& points, const Isometry3d& T_plan_init, const NoiseModel& nm)
      : dt_ns_(static_cast<std::int64_t>(std::llround(1e9 / nm.frame_rate_hz))) {
    GuidanceOptions o;
    o.hold.window_ns = static_cast<std::int64_t>(std::llround(nm.hold_window_s * 1e9));
    session_ = GuidanceSession(o);
    session_.set_role(Role::Head, "head");
    session_.set_role(Role::Maxilla, "maxilla");
    plan::NavigationPlan p;
    p.frame.T_anat_ct = Isometry3d::Identity();
    plan::NavigationSegment m;
    m.name = "maxilla";
    m.T_plan_init = T_plan_init;
    p.segments.push_back(m);
    for (std::size_t i = 0; i < points.size(); ++i)
      p.points.push_back({std::string("P").append(std::to_string(i + 1)), "maxilla", points[i], T_plan_init * points[i]});
    session_.set_plan(std::move(p));
  }

  /// Registers the probed fiducials (tracker frame) onto their CT positions, paired by name.
  const RegistrationResult& register_fiducials(const std::vector<Vector3d>& ct_mm, const std::vector<Vector3d>& tracker_mm) {
    std::vector<NamedPoint> ct, trk;
    for (std::size_t i = 0; i < ct_mm.size(); ++i) {
      const std::string name = std::string("F").append(std::to_string(i + 1));
      ct.push_back({name, ct_mm[i]});
      trk.push_back({name, tracker_mm[i]});
    }
    return session_.register_named_points(ct, trk, false, "", "simulated probe registration").result;
  }

  /// One device frame of both markers.
  void frame(const Isometry3d& T_tracker_head, const Isometry3d& T_tracker_maxilla) {
    ++frame_;
    t_ns_ += dt_ns_;
    for (const auto& [tool, T] : {std::pair{"head", T_tracker_head}, std::pair{"maxilla", T_tracker_maxilla}}) {
      TrackerSample s;
      s.set_tool_name(tool);
      s.set_T_tracker_tool(T.matrix());
      s.device_frame = frame_;
      s.host_time_ns = t_ns_;
      s.status = ToolStatus::Ok;
      session_.ingest(s);
    }
  }

  /// A capture (kind) or, with kind empty, a measurement, over the hold window of frames that
  /// `next` gives (head, maxilla); a hold the session refuses (too much spread) is taken again.
  /// Returns the measurement's reading (empty for a capture).
  template <typename Next>
  std::optional<ChainReading> hold(std::optional<HoldKind> kind, Next next) {
    for (int attempt = 0; attempt < 20; ++attempt) {
      std::string why;
      if (session_.options().hold.window_ns == 0) {
        const auto [H, M] = next();
        frame(H, M);
      }
      const bool started = kind ? session_.request_capture(*kind, t_ns_, &why) : session_.request_measure(t_ns_, &why);
      if (!started) throw std::logic_error("simulated hold refused at its start: " + why);
      while (session_.hold()) {
        const auto [H, M] = next();
        frame(H, M);
      }
      bool refused = false;
      for (const GuidanceEvent& e : session_.take_events()) refused |= e.kind.find("refused") != std::string::npos;
      if (refused) continue;
      if (kind) return std::nullopt;
      return session_.last_measurement()->reading;
    }
    throw std::logic_error("simulated hold refused 20 times");
  }

  /// The guide's live reading of one frame (eq. 15).
  ChainReading live(const Isometry3d& T_tracker_head, const Isometry3d& T_tracker_maxilla) {
    frame(T_tracker_head, T_tracker_maxilla);
    GuidanceReading g = session_.evaluate(t_ns_);
    if (!g.valid()) throw std::logic_error("simulated reading invalid: " + g.reason);
    return std::move(*g.reading);
  }

 private:
  GuidanceSession session_;
  std::int64_t dt_ns_;
  std::uint64_t frame_ = 0;
  std::int64_t t_ns_ = 1'000'000'000;
};

/// Registration of the CT to the tracker with the registration body (CT noise, probed in the
/// tracker with the registration FLE); returns T_ct_tracker.
Isometry3d register_scene(SimulatedGuide& guide, const Scene& s, const Tracker& cam, const NoiseModel& nm, Rng& rng) {
  std::vector<Vector3d> ct, trk;
  for (const auto& r : s.registration_ct_mm) {
    ct.push_back(ct_located(r, nm, rng));
    trk.push_back(probed(s, cam, s.T_tracker_ct * r, nm.registration_fle_mm, rng));
  }
  return *guide.register_fiducials(ct, trk).T_ct_tracker;
}

/// The chain's calibration (eq. 12-14): the registration pose, then the initial maxilla, each
/// captured over the hold from noisy marker poses.
void calibrate(SimulatedGuide& guide, const Scene& s, const Tracker& cam, Rng& rng) {
  const Isometry3d M0 = s.T_tracker_ct * s.T_ct_maxM, H = s.T_tracker_ct * s.T_ct_head;
  auto still = [&] {
    const Isometry3d seen_head = cam.observe(H, rng);
    return std::pair{seen_head, cam.observe(M0, rng)};
  };
  guide.hold(HoldKind::RegistrationPose, still);
  guide.hold(HoldKind::InitialMaxilla, still);
}

/// Per point, shown - planned, from a reading.
std::vector<Vector3d> shown_minus_planned(const ChainReading& r) {
  std::vector<Vector3d> e;
  for (const PointDiscrepancy& p : r.points) e.push_back(p.current_ct_mm - p.planned_ct_mm);
  return e;
}

/// The frames of the maxilla truly moved by T_true, and the head, as the camera sees them.
auto frames_of(const Scene& s, const Tracker& cam, const Isometry3d& T_true, Rng& rng) {
  return [&s, &cam, T_true, &rng] {
    return std::pair{cam.observe(s.T_tracker_ct * s.T_ct_head, rng), cam.observe(s.T_tracker_ct * T_true * s.T_ct_maxM, rng)};
  };
}

/// The guide's live reading (one frame) with the maxilla truly moved by T_true: per point, shown - planned.
std::vector<Vector3d> live_reading(SimulatedGuide& guide, const Scene& s, const Tracker& cam, const Isometry3d& T_true, Rng& rng) {
  const auto [H, M] = frames_of(s, cam, T_true, rng)();
  return shown_minus_planned(guide.live(H, M));
}

/// The measurement (averaged over the hold) with the maxilla truly moved by T_true.
std::vector<Vector3d> measured(SimulatedGuide& guide, const Scene& s, const Tracker& cam, const Isometry3d& T_true, Rng& rng) {
  return shown_minus_planned(*guide.hold(std::nullopt, frames_of(s, cam, T_true, rng)));
}

void check(const ExperimentOptions& o) {
  const NoiseModel& n = o.noise;
  for (double v : {n.jitter_rms_mm, n.systematic_rms_mm, n.tracker_marker_rms_mm, n.registration_fle_mm, n.probe_pointing_rms_mm,
                   n.ct_voxel_mm, n.hand_translation_sd_mm, n.hand_rotation_sd_deg, n.guide_threshold_mm, n.hold_window_s, o.move_mm,
                   o.move_deg})
    if (!(v >= 0) || !std::isfinite(v)) throw ArgumentError("experiments: noise figures and moves must be finite and >= 0");
  if (!(n.frame_rate_hz >= 1 && n.frame_rate_hz <= 1000)) throw ArgumentError("experiments: frame rate must be 1 to 1000 Hz");
  if (n.hold_window_s > 10) throw ArgumentError("experiments: hold window over 10 s");
  if (o.fiducials < 3 || o.measurements < 2 || o.clinical_cases < 1 || o.clinical_landmarks < 2 || n.max_attempts < 1)
    throw ArgumentError("experiments: needs >= 3 fiducials, >= 2 measurements, >= 1 case, >= 2 landmarks, >= 1 attempt");
}

std::vector<double> norms(const std::vector<Vector3d>& e) {
  std::vector<double> n;
  for (const auto& v : e) n.push_back(v.norm());
  return n;
}

bool any_noise(const NoiseModel& nm) {
  return (nm.tracker == TrackerModel::WorstCase ? nm.tracker_marker_rms_mm : nm.jitter_rms_mm + nm.systematic_rms_mm) > 0 ||
         nm.registration_fle_mm > 0 || nm.probe_pointing_rms_mm > 0 || nm.ct_voxel_mm > 0 || nm.hand_translation_sd_mm > 0 ||
         nm.hand_rotation_sd_deg > 0;
}

}  // namespace

const char* tracker_model_name(TrackerModel m) noexcept { return m == TrackerModel::WorstCase ? "worst-case" : "realistic"; }

NoiseModel NoiseModel::silenced() const {
  NoiseModel n = *this;
  n.jitter_rms_mm = n.systematic_rms_mm = n.tracker_marker_rms_mm = 0;
  n.registration_fle_mm = n.probe_pointing_rms_mm = n.ct_voxel_mm = 0;
  n.hand_translation_sd_mm = n.hand_rotation_sd_deg = 0;
  return n;
}

NoiseModel NoiseModel::none() { return NoiseModel{}.silenced(); }

NoiseModel NoiseModel::worst_case() {
  NoiseModel n;
  n.tracker = TrackerModel::WorstCase;
  n.hold_window_s = 0;
  return n;
}

int NoiseModel::hold_frames() const { return static_cast<int>(std::floor(hold_window_s * frame_rate_hz + 1e-9)) + 1; }

ErrorSummary summarize_errors(const std::vector<Vector3d>& e) {
  if (e.size() < 2) throw ArgumentError("summarize_errors: needs at least 2 errors");
  ErrorSummary s;
  s.n = static_cast<int>(e.size());
  const auto d = norms(e);
  s.mean_mm = stats::mean(d);
  s.sd_mm = stats::standard_deviation(d);
  s.min_mm = *std::min_element(d.begin(), d.end());
  s.max_mm = *std::max_element(d.begin(), d.end());
  double sq = 0;
  for (double v : d) sq += v * v;
  s.rms_3d_mm = std::sqrt(sq / static_cast<double>(d.size()));
  for (int k = 0; k < 3; ++k) {
    std::vector<double> a;
    double s2 = 0;
    for (const auto& v : e) {
      a.push_back(std::fabs(v[k]));
      s2 += v[k] * v[k];
    }
    s.abs_mean_mm[k] = stats::mean(a);
    s.abs_sd_mm[k] = stats::standard_deviation(a);
    s.rms_mm[k] = std::sqrt(s2 / static_cast<double>(e.size()));
  }
  return s;
}

std::vector<std::pair<std::string, Isometry3d>> simple_condition_moves(double move_mm, double move_deg) {
  const Vector3d c = make_scene().arch_centre_ct_mm;
  std::vector<std::pair<std::string, Isometry3d>> m;
  char mm[32], deg[32];
  std::snprintf(mm, sizeof mm, "%gmm", move_mm);
  std::snprintf(deg, sizeof deg, "%gdeg", move_deg);
  static const std::array<const char*, 3> tn{"X direction", "Y direction", "Z direction"};
  static const std::array<const char*, 3> rn{"Cant", "Pitch", "Yaw"};  // about y (AP), x (LR), z (SI)
  static const std::array<int, 3> r_axis{1, 0, 2};
  for (int k = 0; k < 3; ++k)
    for (int sign : {1, -1}) {
      Vector3d t = Vector3d::Zero();
      t[k] = sign * move_mm;
      m.emplace_back(std::string(tn[static_cast<size_t>(k)]).append(sign > 0 ? " (+" : " (-").append(mm).append(")"),
                     move_about(c, Vector3d::Zero(), t));
    }
  for (int k = 0; k < 3; ++k)
    for (int sign : {1, -1}) {
      Vector3d r = Vector3d::Zero();
      r[r_axis[static_cast<size_t>(k)]] = sign * deg_to_rad(move_deg);
      m.emplace_back(std::string(rn[static_cast<size_t>(k)]).append(sign > 0 ? " (+" : " (-").append(deg).append(")"),
                     move_about(c, r, Vector3d::Zero()));
    }
  return m;
}

SimpleExperiment run_simple_condition(const ExperimentOptions& o) {
  check(o);
  const NoiseModel& nm = o.noise;
  const Scene s = make_scene();
  const auto fid = arch_points(s, o.fiducials, 3.0);
  Rng rng(o.seed);
  SimpleExperiment ex;
  std::vector<double> all_sys, all_conv;
  std::vector<std::vector<double>> g_sys, g_conv;
  const bool hand = nm.hand_translation_sd_mm > 0 || nm.hand_rotation_sd_deg > 0;
  const bool noisy = any_noise(nm);
  int gi = 0;
  for (const auto& [name, T_plan] : simple_condition_moves(o.move_mm, o.move_deg)) {
    SurgeryResult r;
    r.name = name;
    r.T_plan_init = T_plan;
    // One surgery: its own camera field (redrawn between experiments, constant during one).
    const Tracker cam(nm, s.T_tracker_ct * s.arch_centre_ct_mm, rng);
    SimulatedGuide guide(fid, T_plan, nm);
    const Isometry3d T_ct_tracker = register_scene(guide, s, cam, nm, rng);
    calibrate(guide, s, cam, rng);
    std::vector<Vector3d> probe_init;
    for (const auto& p : fid) probe_init.push_back(probed(s, cam, s.T_tracker_ct * p, nm.probe_pointing_rms_mm, rng));
    std::vector<Vector3d> planned;
    for (const auto& p : fid) planned.push_back(T_plan * p);
    const Vector3d centre = T_plan * s.arch_centre_ct_mm;
    // The surgeon places the segment until the live guide shows every fiducial within the threshold.
    Isometry3d T_true = T_plan;
    double best = std::numeric_limits<double>::infinity();
    for (int a = 1; a <= nm.max_attempts; ++a) {
      const Isometry3d T_try = move_about(centre, gaussian3(rng, deg_to_rad(nm.hand_rotation_sd_deg)),
                                          gaussian3(rng, nm.hand_translation_sd_mm)) * T_plan;
      double shown = 0;
      for (const Vector3d& e : live_reading(guide, s, cam, T_try, rng)) shown = std::max(shown, e.norm());
      if (shown < best) {
        best = shown;
        T_true = T_try;
      }
      r.attempts = a;
      if (shown < nm.guide_threshold_mm || !hand) break;
    }
    std::vector<Vector3d> es, ec, et;
    std::vector<double> ds, dc;
    for (int m = 0; m < o.measurements; ++m) {
      const std::vector<Vector3d> shown = measured(guide, s, cam, T_true, rng);
      for (size_t i = 0; i < fid.size(); ++i) {
        ErrorReading e;
        e.group = gi;
        e.point = static_cast<int>(i);
        e.measurement = m;
        e.system_mm = shown[i];
        const Vector3d probe_final = probed(s, cam, s.T_tracker_ct * T_true * fid[i], nm.probe_pointing_rms_mm, rng);
        e.conventional_mm = T_ct_tracker.linear() * (probe_final - probe_init[i]) - (planned[i] - fid[i]);
        e.true_mm = T_true * fid[i] - planned[i];
        es.push_back(e.system_mm);
        ec.push_back(e.conventional_mm);
        et.push_back(e.true_mm);
        ex.readings.push_back(e);
      }
    }
    r.system = summarize_errors(es);
    r.conventional = summarize_errors(ec);
    r.truth = summarize_errors(et);
    ds = norms(es);
    dc = norms(ec);
    if (noisy) r.t_test = stats::student_t_test(ds, dc);
    all_sys.insert(all_sys.end(), ds.begin(), ds.end());
    all_conv.insert(all_conv.end(), dc.begin(), dc.end());
    g_sys.push_back(ds);
    g_conv.push_back(dc);
    ex.surgeries.push_back(r);
    ++gi;
  }
  std::vector<Vector3d> es, ec, et;
  for (const auto& e : ex.readings) {
    es.push_back(e.system_mm);
    ec.push_back(e.conventional_mm);
    et.push_back(e.true_mm);
  }
  ex.system_total = summarize_errors(es);
  ex.conventional_total = summarize_errors(ec);
  ex.true_total = summarize_errors(et);
  if (noisy) {
    ex.t_test = stats::student_t_test(all_sys, all_conv);
    ex.anova_system = stats::one_way_anova(g_sys);
    ex.anova_conventional = stats::one_way_anova(g_conv);
  }
  return ex;
}

ClinicalExperiment run_clinical_condition(const ExperimentOptions& o) {
  check(o);
  const NoiseModel& nm = o.noise;
  const Scene s = make_scene();
  const auto lm = arch_points(s, o.clinical_landmarks, 6.0);
  Rng rng(o.seed ^ 0x9E3779B97F4A7C15ull);
  ClinicalExperiment ex;
  std::vector<Vector3d> all, all_true;
  for (int ci = 0; ci < o.clinical_cases; ++ci) {
    ClinicalCase cc;
    // The paper plan, in the articulator frame (taken as the true CT frame): advancement and
    // impaction of a few mm, rotations of a few degrees.
    const Isometry3d P = move_about(s.arch_centre_ct_mm, gaussian3(rng, deg_to_rad(2.0)), gaussian3(rng, 3.0));
    const Tracker cam(nm, s.T_tracker_ct * s.arch_centre_ct_mm, rng);
    // CT aligned to the articulator by paired points (CT noise, probed articulator positions):
    // the virtual plan is the paper plan seen through the estimated alignment D.
    std::vector<Vector3d> ct, art;
    for (const auto& r : s.registration_ct_mm) {
      ct.push_back(ct_located(r, nm, rng));
      art.push_back(s.T_tracker_ct.inverse() * probed(s, cam, s.T_tracker_ct * r, nm.registration_fle_mm, rng));
    }
    const Isometry3d D = register_points(art, ct).T_ct_tracker;  // maps CT into the articulator frame
    const Isometry3d T_virtual = D.inverse() * P * D;              // the plan as the guide system has it
    cc.T_plan_init = T_virtual;
    SimulatedGuide guide(lm, T_virtual, nm);
    register_scene(guide, s, cam, nm, rng);
    calibrate(guide, s, cam, rng);
    std::vector<Vector3d> e3, t3;
    for (int m = 0; m < o.measurements; ++m) {
      const std::vector<Vector3d> shown = measured(guide, s, cam, P, rng);  // the cast mounted in its model-surgery position
      for (size_t i = 0; i < lm.size(); ++i) {
        ErrorReading e;
        e.group = ci;
        e.point = static_cast<int>(i);
        e.measurement = m;
        e.system_mm = shown[i];
        e.true_mm = P * lm[i] - T_virtual * lm[i];
        e3.push_back(e.system_mm);
        t3.push_back(e.true_mm);
        all.push_back(e.system_mm);
        all_true.push_back(e.true_mm);
        ex.readings.push_back(e);
      }
    }
    cc.system = summarize_errors(e3);
    cc.truth = summarize_errors(t3);
    ex.cases.push_back(cc);
  }
  ex.total = summarize_errors(all);
  ex.true_total = summarize_errors(all_true);
  return ex;
}

std::vector<BudgetRow> error_budget(const ExperimentOptions& o) {
  check(o);
  const NoiseModel& n = o.noise;
  const NoiseModel quiet = n.silenced();
  char b[160];
  std::vector<std::pair<BudgetRow, NoiseModel>> runs;
  auto add = [&](const char* source, const std::string& parameter, auto set) {
    NoiseModel m = quiet;
    set(m);
    BudgetRow r;
    r.source = source;
    r.parameter = parameter;
    runs.emplace_back(r, m);
  };
  if (n.tracker == TrackerModel::Realistic) {
    std::snprintf(b, sizeof b, "%.2f mm RMS per marker per frame", n.jitter_rms_mm);
    add("tracker jitter", b, [&](NoiseModel& m) { m.jitter_rms_mm = n.jitter_rms_mm; });
    std::snprintf(b, sizeof b, "%.2f mm RMS over the volume, fixed per surgery", n.systematic_rms_mm);
    add("systematic field", b, [&](NoiseModel& m) { m.systematic_rms_mm = n.systematic_rms_mm; });
  } else {
    std::snprintf(b, sizeof b, "%.2f mm RMS per marker, every frame", n.tracker_marker_rms_mm);
    add("tracker noise (worst case)", b, [&](NoiseModel& m) { m.tracker_marker_rms_mm = n.tracker_marker_rms_mm; });
  }
  std::snprintf(b, sizeof b, "%.2f mm RMS probing 6 fiducials", n.registration_fle_mm);
  add("registration FLE", b, [&](NoiseModel& m) { m.registration_fle_mm = n.registration_fle_mm; });
  std::snprintf(b, sizeof b, "%.2f mm voxel", n.ct_voxel_mm);
  add("CT voxel", b, [&](NoiseModel& m) { m.ct_voxel_mm = n.ct_voxel_mm; });
  std::snprintf(b, sizeof b, "%.2f mm RMS on each evaluation fiducial", n.probe_pointing_rms_mm);
  add("probe pointing", b, [&](NoiseModel& m) { m.probe_pointing_rms_mm = n.probe_pointing_rms_mm; });
  std::snprintf(b, sizeof b, "%.2f mm / %.2f deg SD a placement, stop < %.2f mm", n.hand_translation_sd_mm, n.hand_rotation_sd_deg,
                n.guide_threshold_mm);
  add("hand placement, guide threshold", b, [&](NoiseModel& m) {
    m.hand_translation_sd_mm = n.hand_translation_sd_mm;
    m.hand_rotation_sd_deg = n.hand_rotation_sd_deg;
  });
  add("all together", "every figure above", [&](NoiseModel& m) { m = n; });
  std::vector<BudgetRow> out;
  for (auto& [row, m] : runs) {
    ExperimentOptions e = o;
    e.noise = m;
    const SimpleExperiment ex = run_simple_condition(e);
    row.system = ex.system_total;
    row.truth = ex.true_total;
    row.conventional = ex.conventional_total;
    out.push_back(row);
  }
  return out;
}

double predicted_tracker_only_system_rms_mm(const ExperimentOptions& o, const Isometry3d& T_plan_init) {
  check(o);
  const Scene s = make_scene();
  const auto fid = arch_points(s, o.fiducials, 3.0);
  const double f = o.noise.tracker == TrackerModel::WorstCase ? o.noise.tracker_marker_rms_mm : o.noise.jitter_rms_mm;
  double sum = 0;
  for (const auto& p : fid) {
    const double tm = predicted_tre_mm(array_geometry(), f, s.T_ct_maxM.inverse() * p);
    const double hi = predicted_tre_mm(array_geometry(), f, s.T_ct_head.inverse() * p);
    const double hn = predicted_tre_mm(array_geometry(), f, s.T_ct_head.inverse() * (T_plan_init * p));
    sum += 2 * tm * tm + hi * hi + hn * hn;
  }
  return std::sqrt(sum / static_cast<double>(fid.size()) / static_cast<double>(o.noise.hold_frames()));
}

}  // namespace og::nav
