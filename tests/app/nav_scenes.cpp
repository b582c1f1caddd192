// Navigate-mode scenes for the golden snapshots (nav_scenes.h): injected samples, a fixed clock.
#include "nav_scenes.h"

#include <Eigen/Geometry>
#include <stdexcept>

#include "session.h"

namespace og::test {

void stage_nav_scene(og::app::Session& session, NavScene scene) {
  using Eigen::AngleAxisd;
  using Eigen::Isometry3d;
  using Eigen::Vector3d;
  og::app::NavController& nc = session.nav();
  nc.reset();
  og::app::NavState& n = nc.state();
  // The USB list is the machine's: a fixed one keeps the pictures the same everywhere.
  n.usb_listed = true;
  og::nav::UsbDevice ftdi;
  ftdi.vendor_id = 0x0403;
  ftdi.product_id = 0x6001;
  ftdi.description = "FTDI FT232R USB-serial";
  ftdi.tty = "/dev/ttyUSB0";
  n.usb_devices = {ftdi};
  nc.use_current_plan(session.plan().state().result.get());
  const auto& staged_plan = n.guidance.plan();
  if (!staged_plan || !staged_plan->find_segment("maxilla")) throw std::runtime_error("navigate snapshots need a plan with a maxilla");
  if (scene == NavScene::Disconnected) return;
  // The scenario (tracker frame, mm): head and marker poses, the registration.
  Isometry3d T_ct_tracker = Isometry3d::Identity();
  T_ct_tracker.linear() = (AngleAxisd(1.2, Vector3d::UnitX()) * AngleAxisd(0.3, Vector3d::UnitZ())).toRotationMatrix();
  T_ct_tracker.translation() = Vector3d(130, -190, 1400);
  Isometry3d T_tracker_head = Isometry3d::Identity();
  T_tracker_head.linear() = AngleAxisd(0.17, Vector3d::UnitY()).toRotationMatrix();
  T_tracker_head.translation() = Vector3d(-60, 40, -1400);
  Isometry3d T_tracker_maxR = Isometry3d::Identity();
  T_tracker_maxR.linear() = AngleAxisd(0.35, Vector3d::UnitX()).toRotationMatrix();
  T_tracker_maxR.translation() = Vector3d(10, -20, -1450);
  Isometry3d T_tracker_maxPi = Isometry3d::Identity();
  T_tracker_maxPi.linear() = AngleAxisd(0.44, Vector3d::UnitX()).toRotationMatrix();
  T_tracker_maxPi.translation() = Vector3d(15, -25, -1440);
  // The probe's tip (tool frame (0, 0, -160)) on the first point of interest's planned position,
  // its shaft going anterior and up; its tracker pose follows the head.
  const Isometry3d T_ct_head = T_ct_tracker * T_tracker_head;
  Isometry3d T_ct_probe = Isometry3d::Identity();
  for (const auto& p : staged_plan->points)
    if (p.segment == "maxilla") {
      const Vector3d d = Vector3d(0, -1, 0.6).normalized();
      T_ct_probe.linear() = Eigen::Quaterniond::FromTwoVectors(Vector3d::UnitZ(), d).toRotationMatrix();
      T_ct_probe.translation() = p.planned_ct_mm + 160.0 * d;
      break;
    }
  Isometry3d T_tracker_probe = T_tracker_head * T_ct_head.inverse() * T_ct_probe;
  std::uint64_t frame = 1000;
  auto inject = [&](const char* tool, const Isometry3d& T, std::int64_t t_ns, og::nav::ToolStatus status) {
    og::nav::TrackerSample smp;
    smp.set_tool_name(tool);
    smp.set_T_tracker_tool(T.matrix());
    smp.device_frame = frame;
    smp.host_time_ns = t_ns;
    smp.status = status;
    nc.inject(smp);
  };
  // Two frames 1 s (60 device frames) apart per instant, so every tool shows its 60 Hz.
  auto instant = [&](std::int64_t t_ns, const Isometry3d& head, const Isometry3d& maxilla, og::nav::ToolStatus maxilla_status) {
    for (int k = 0; k < 2; ++k) {
      const std::int64_t t = t_ns - (1 - k) * 1'000'000'000;
      inject("head", head, t, og::nav::ToolStatus::Ok);
      inject("maxilla", maxilla, t, maxilla_status);
      inject("probe", T_tracker_probe, t, og::nav::ToolStatus::Ok);
      frame += 60;
    }
    n.clock_override_ns = t_ns + 12'000'000;  // 12 ms tracker-to-screen
    nc.update();
  };
  const std::int64_t t0 = 1'000'000'000'000;
  // The tools held still for 0.6 s at 60 Hz: the hold-still window (0.5 s) fills.
  auto hold_still = [&](std::int64_t t_ns, const Isometry3d& head, const Isometry3d& marker, const Isometry3d& probe, int frames) {
    std::int64_t t = t_ns;
    for (int k = 0; k < frames; ++k, t += 16'666'667) {
      inject("head", head, t, og::nav::ToolStatus::Ok);
      inject("maxilla", marker, t, og::nav::ToolStatus::Ok);
      inject("probe", probe, t, og::nav::ToolStatus::Ok);
      ++frame;
    }
    n.clock_override_ns = t;
    nc.update();
  };
  instant(t0, T_tracker_head, T_tracker_maxR, og::nav::ToolStatus::Ok);
  if (scene == NavScene::Collecting) {
    // Six CT fiducials around the maxilla's points; four recorded with the probe (tracker frame,
    // each held still for the window at 60 Hz, small known errors), the fourth 1.6 mm off and
    // excluded.
    Vector3d centre = Vector3d::Zero();
    for (const auto& p : staged_plan->points) centre += p.initial_ct_mm;
    if (!staged_plan->points.empty()) centre /= double(staged_plan->points.size());
    const Vector3d offsets[6] = {{-30, -15, -10}, {30, -15, -10}, {-25, 10, 15}, {25, 10, 15}, {0, -25, 20}, {0, 20, -20}};
    std::vector<og::nav::NamedPoint> ct;
    for (int i = 0; i < 6; ++i) ct.push_back({"F" + std::to_string(i + 1), centre + offsets[i]});
    n.guidance.set_role(og::nav::Role::Probe, "probe");
    const og::nav::ProbeTip tip{"probe", Vector3d(0, 0, -160)};
    n.guidance.start_collection(tip, ct);
    const Vector3d errors[4] = {{0.15, -0.1, 0.05}, {-0.1, 0.2, 0.1}, {0.05, 0.1, -0.25}, {1.2, -0.8, 0.7}};
    std::int64_t t = t0 + 100'000'000;
    for (int i = 0; i < 4; ++i) {
      n.clock_override_ns = t;
      if (!nc.collect_record()) throw std::runtime_error(n.message);
      const Vector3d p_tracker = T_ct_tracker.inverse() * (ct[size_t(i)].p_mm + errors[i]);
      Isometry3d T = T_tracker_probe;
      T.translation() = p_tracker - T.linear() * tip.tip_probe_mm;
      hold_still(t, T_tracker_head, T_tracker_maxR, T, 37);
      if (n.guidance.collection()->recorded() != size_t(i + 1)) throw std::runtime_error(n.message);
      t += 1'000'000'000;
    }
    nc.collect_toggle_exclude(3);
    nc.update();
    return;
  }
  og::nav::RegistrationResult reg;
  reg.T_ct_tracker = T_ct_tracker;
  reg.fre_rms_mm = 0.31;
  const double residuals[6] = {0.22, 0.35, 0.28, 0.41, 0.19, 0.33};
  for (int i = 0; i < 6; ++i) reg.residuals.push_back({"F" + std::to_string(i + 1), residuals[i], true});
  nc.set_registration(reg, "registration.json");
  if (scene == NavScene::Registration) return;
  if (!nc.capture_registration()) throw std::runtime_error(n.message);
  if (scene == NavScene::Capturing) {  // 0.3 s into the 0.5 s hold
    hold_still(t0 + 20'000'000, T_tracker_head, T_tracker_maxR, T_tracker_probe, 19);
    return;
  }
  hold_still(t0 + 20'000'000, T_tracker_head, T_tracker_maxR, T_tracker_probe, 37);
  if (!n.guidance.registration_pose_captured()) throw std::runtime_error(n.message);
  instant(t0 + 3'000'000'000, T_tracker_head, T_tracker_maxPi, og::nav::ToolStatus::Ok);
  if (!nc.capture_maxilla()) throw std::runtime_error(n.message);
  hold_still(t0 + 3'020'000'000, T_tracker_head, T_tracker_maxPi, T_tracker_probe, 37);
  if (!n.guidance.chain()) throw std::runtime_error(n.message);
  // Now: the patient's head turned a little (it cancels) and the maxilla moved by the plan's move
  // (plus 2 mm along CT +x when out of tolerance).
  Isometry3d T_now_init = staged_plan->find_segment("maxilla")->T_plan_init;
  if (scene == NavScene::OutOfTolerance) T_now_init = Eigen::Translation3d(2.5, 0, 0) * T_now_init;
  Isometry3d patient = Isometry3d::Identity();
  patient.linear() = AngleAxisd(0.05, Vector3d::UnitZ()).toRotationMatrix();
  patient.translation() = Vector3d(4, -3, 2);
  const Isometry3d T_tracker_head_now = patient * T_tracker_head;
  const Isometry3d T_ct_maxPi = T_ct_tracker * T_tracker_maxPi;
  T_tracker_probe = T_tracker_head_now * T_ct_head.inverse() * T_ct_probe;
  const Isometry3d T_tracker_maxP = T_tracker_head_now * T_ct_head.inverse() * T_now_init * T_ct_maxPi;
  instant(t0 + 6'000'000'000, T_tracker_head_now, T_tracker_maxP,
          scene == NavScene::ToolMissing ? og::nav::ToolStatus::Missing : og::nav::ToolStatus::Ok);
  if (scene == NavScene::Stale) n.clock_override_ns = t0 + 6'000'000'000 + 250'000'000;
  nc.update();
}

std::function<void(og::app::Session&)> nav_scene(NavScene scene) {
  return [scene](og::app::Session& session) {
    stage_nav_scene(session, scene);
    og::app::NavState& n = session.nav().state();
    // The panel's step for the scene: where the operator is in the workflow.
    using S = og::app::NavStep;
    switch (scene) {
      case NavScene::Disconnected: n.step = S::Tracker; break;
      case NavScene::Registration:
      case NavScene::Collecting: n.step = S::Registration; break;
      case NavScene::Capturing: n.step = S::Capture; break;
      default: n.step = S::Guide; break;
    }
  };
}

}  // namespace og::test
