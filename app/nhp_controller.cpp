// NHP mode's controller: og_nhp's photograph reading, marker detection and solve behind the panel's
// actions; the result becomes a `frame nhp` plan operation (an NhpEffect the Session adds).
#include "nhp_controller.h"

#include <cmath>
#include <cstdio>

#include "engine/error.h"
#include "engine/frames.h"
#include "nhp/calibration.h"
#include "overloaded.h"
#include "steps.h"

namespace og::app {

nhp::CameraModel nhp_camera_of(const NhpState& n) {
  if (!n.photo) throw ArgumentError("load the photograph first");
  if (n.calibration) {
    if (n.calibration->width_px != n.photo->width || n.calibration->height_px != n.photo->height)
      throw ArgumentError("the calibration is for photographs of another size");
    return *n.calibration;
  }
  // Both lens numbers given: camera_for_photo does not look at the file's EXIF.
  std::optional<double> f_px, focal, sensor;
  if (n.f_px > 0) f_px = double(n.f_px);
  else {
    focal = double(n.focal_mm);
    sensor = double(n.sensor_mm);
  }
  return nhp::camera_for_photo(n.photo_loaded, n.photo->width, n.photo->height, f_px, focal, sensor);
}

NhpController::NhpController(JobRunner jobs, IoRunner io) : jobs_(std::move(jobs)), io_(std::move(io)) {}

void NhpController::reset() {
  NhpState fresh;
  fresh.focal_mm = n_.focal_mm;
  fresh.sensor_mm = n_.sensor_mm;
  fresh.f_px = n_.f_px;
  fresh.camera_file = n_.camera_file;
  fresh.calibration = n_.calibration;
  fresh.calibration_from = n_.calibration_from;
  n_ = std::move(fresh);
  update();
}

void NhpController::update() {
  try {
    n_.camera = nhp_camera_of(n_);
    n_.camera_problem.clear();
  } catch (const std::exception& e) {
    n_.camera.reset();
    n_.camera_problem = e.what();
  }
}

NhpEffect NhpController::apply(const NhpAction& action, const NhpContext& context, bool busy) {
  namespace a = nhp_action;
  NhpEffect effect;
  const bool job = std::holds_alternative<a::LoadPhoto>(action) || std::holds_alternative<a::Detect>(action) ||
                   std::holds_alternative<a::Solve>(action);
  if (job && busy) {
    n_.message = "Wait for the running job to finish.";
    return effect;
  }
  std::visit(Overloaded{
                 [&](const a::SetText& t) {
                   (t.field == a::SetText::Field::PhotoPath ? n_.photo_path : n_.camera_file) = t.text;
                 },
                 [&](const a::SetLens& l) {
                   n_.focal_mm = l.focal_mm;
                   n_.sensor_mm = l.sensor_mm;
                   n_.f_px = l.f_px;
                 },
                 [&](const a::LoadPhoto& l) { load_photo(l.path.empty() ? n_.photo_path : l.path); },
                 [&](const a::LoadCalibration&) { load_calibration(n_.camera_file); },
                 [&](const a::Detect&) { detect(context.volume); },
                 [&](const a::SetMarkerDiameter& d) {
                   // 0 (measure), or a diameter the CT detector accepts; anything else is refused.
                   if (d.diameter_mm == 0.0f ||
                       (d.diameter_mm >= nhp::kMinKnownMarkerDiameterMm && d.diameter_mm <= nhp::kMaxKnownMarkerDiameterMm)) {
                     n_.marker_diameter_mm = d.diameter_mm;
                   } else {
                     char b[120];
                     std::snprintf(b, sizeof b, "The marker diameter must be %g to %g mm, or 0 to measure it.",
                                   nhp::kMinKnownMarkerDiameterMm, nhp::kMaxKnownMarkerDiameterMm);
                     n_.message = b;
                   }
                 },
                 [&](const a::ToggleTool& t) { n_.tool = n_.tool == t.tool ? NhpState::Tool::None : t.tool; },
                 [&](const a::ClickPhoto& c) { click_photo(c.p_px); },
                 [&](const a::DeleteSelected&) { delete_selected(); },
                 [&](const a::DeleteCtMarker& d) { delete_ct_marker(d.index); },
                 [&](const a::AddCtMarkerAtCursor&) { add_ct_marker(context.cursor_mm); },
                 [&](const a::PairSelected& p) { pair_selected(p.ct_index); },
                 [&](const a::UseManualPairs& u) {
                   n_.use_manual_pairs = u.use;
                   n_.solution.reset();
                 },
                 [&](const a::ClearPairs&) {
                   n_.manual_pairs.clear();
                   n_.solution.reset();
                 },
                 [&](const a::Solve&) { solve(); },
                 [&](const a::ShowPhoto&) { n_.view_photo = true; },
                 [&](const a::SetStep& st) { n_.step = st.step; },
                 [&](const a::ShowSkull& s) {
                   if (!n_.solution) return;
                   n_.view_photo = false;
                   n_.show_after = s.after;
                   effect.view_frame = s.after ? view_frame_of(n_.solution->R_nhp_ct) : Eigen::Matrix3d::Identity();
                 },
                 [&](const a::ApplyToCase&) {
                   if (!n_.solution) {
                     n_.message = "Solve first.";
                     return;
                   }
                   if (!context.volume) {
                     n_.message = "Open the CT first.";
                     return;
                   }
                   plan::OpFrame f;
                   f.nhp = true;
                   // Rounded to 1e-9 (a readable script line); still a rotation to far better than 1e-6.
                   for (int i = 0; i < 3; ++i)
                     for (int j = 0; j < 3; ++j) f.R_anat_ct(i, j) = std::round(n_.solution->R_nhp_ct(i, j) * 1e9) / 1e9;
                   effect.frame_op = f;
                   n_.message = "Applied: the case's axes are the natural head position's (a 'frame nhp' line in the plan).";
                 },
             },
             action);
  update();
  return effect;
}

void NhpController::load_photo(const std::string& path) {
  if (path.empty()) {
    n_.message = "Type the photograph's file first.";
    return;
  }
  jobs_("Reading the photograph", [this, path](Progress&) -> std::function<void()> {
    try {
      auto img = std::make_shared<const Image>(nhp::read_photo(path));
      return [this, img, path] {
        n_.photo = img;
        n_.photo_loaded = path;
        n_.photo_markers.clear();
        n_.manual_pairs.clear();
        n_.solution.reset();
        n_.selected_marker = -1;
        n_.view_photo = true;
        char b[160];
        std::snprintf(b, sizeof b, "Photograph %d x %d px. Detect the markers next.", img->width, img->height);
        n_.message = b;
        update();
      };
    } catch (const std::exception& e) {
      const std::string msg = e.what();
      return [this, msg] { n_.message = "Not loaded: " + msg; };
    }
  });
}

void NhpController::load_calibration(const std::string& path) {
  if (path.empty()) {
    n_.calibration.reset();
    n_.calibration_from.clear();
    n_.message = "No calibration: the camera is the lens fields'.";
    return;
  }
  io_([this, path]() -> std::function<void()> {
    try {
      auto c = nhp::read_camera_json(path);
      return [this, c, path] {
        n_.calibration = c;
        n_.calibration_from = path;
        n_.solution.reset();
        n_.message = "Calibration " + path + " in use.";
        update();
      };
    } catch (const std::exception& e) {
      const std::string msg = e.what();
      return [this, msg] {
        n_.calibration.reset();
        n_.calibration_from.clear();
        n_.message = "Calibration not read: " + msg;
        update();
      };
    }
  });
}

void NhpController::detect(const std::shared_ptr<const Volume>& volume) {
  if (!n_.photo || !volume) {
    n_.message = n_.photo ? "Open the CT first." : "Load the photograph first.";
    return;
  }
  auto photo = n_.photo;
  nhp::CtMarkerParams ct_params;
  ct_params.sphere_diameter_mm = n_.marker_diameter_mm;
  jobs_("Finding the markers", [this, photo, volume, ct_params](Progress& progress) -> std::function<void()> {
    try {
      auto pm = nhp::detect_photo_markers(*photo);
      progress.set(0.5f);
      auto cm = nhp::detect_ct_markers(*volume, ct_params);
      return [this, pm, cm, photo] {
        if (n_.photo != photo) return;  // another photograph was loaded meanwhile
        n_.photo_markers = pm;
        n_.ct_markers = cm;
        n_.manual_pairs.clear();
        n_.selected_marker = -1;
        n_.solution.reset();
        n_.message = std::to_string(pm.size()) + " markers in the photograph, " + std::to_string(cm.size()) +
                     " in the CT. Correct them if needed, then Solve.";
      };
    } catch (const std::exception& e) {
      const std::string msg = e.what();
      return [this, msg] { n_.message = "Detection failed: " + msg; };
    }
  });
}

void NhpController::solve() {
  update();
  if (!n_.camera) {
    n_.message = "Camera: " + n_.camera_problem;
    return;
  }
  nhp::NhpSolveOptions opt;
  if (n_.use_manual_pairs) {
    if (n_.manual_pairs.size() < 4) {
      n_.message = "Pair at least 4 markers by hand (select a photo marker, choose its CT marker), or untick 'use my pairing'.";
      return;
    }
    opt.manual_pairs = n_.manual_pairs;
  }
  jobs_("Solving the head position",
        [this, pm = n_.photo_markers, cm = n_.ct_markers, cam = *n_.camera, opt](Progress&) -> std::function<void()> {
          try {
            auto sol = nhp::solve_nhp(pm, cm, cam, opt);
            return [this, sol] {
              n_.solution = sol;
              n_.message = sol.message;
            };
          } catch (const std::exception& e) {
            const std::string msg = e.what();
            return [this, msg] { n_.message = "Not solved: " + msg; };
          }
        });
}

void NhpController::click_photo(const Eigen::Vector2d& p_px) {
  if (n_.tool == NhpState::Tool::Add) {
    nhp::PhotoMarker m;
    m.centre_px = p_px;
    m.radius_px = 6;
    m.score = 1;  // placed by the user
    n_.photo_markers.push_back(m);
    n_.selected_marker = int(n_.photo_markers.size()) - 1;
    n_.tool = NhpState::Tool::None;
    n_.solution.reset();
    return;
  }
  if (n_.tool == NhpState::Tool::Move && n_.selected_marker >= 0 && size_t(n_.selected_marker) < n_.photo_markers.size()) {
    n_.photo_markers[size_t(n_.selected_marker)].centre_px = p_px;
    n_.tool = NhpState::Tool::None;
    n_.solution.reset();
    return;
  }
  // Select the nearest marker within 30 px.
  n_.selected_marker = -1;
  double best = 30.0;
  for (size_t i = 0; i < n_.photo_markers.size(); ++i) {
    const double d = (n_.photo_markers[i].centre_px - p_px).norm();
    if (d < best) {
      best = d;
      n_.selected_marker = int(i);
    }
  }
}

void NhpController::delete_selected() {
  if (n_.selected_marker < 0 || size_t(n_.selected_marker) >= n_.photo_markers.size()) return;
  const int gone = n_.selected_marker;
  n_.photo_markers.erase(n_.photo_markers.begin() + gone);
  // The pairing follows the renumbering.
  std::vector<nhp::MarkerPair> kept;
  for (auto pr : n_.manual_pairs) {
    if (pr.photo == gone) continue;
    if (pr.photo > gone) --pr.photo;
    kept.push_back(pr);
  }
  n_.manual_pairs = kept;
  n_.selected_marker = -1;
  if (n_.tool == NhpState::Tool::Move) n_.tool = NhpState::Tool::None;
  n_.solution.reset();
}

void NhpController::delete_ct_marker(int index) {
  if (index < 0 || size_t(index) >= n_.ct_markers.size()) return;
  n_.ct_markers.erase(n_.ct_markers.begin() + index);
  std::vector<nhp::MarkerPair> kept;
  for (auto pr : n_.manual_pairs) {
    if (pr.ct == index) continue;
    if (pr.ct > index) --pr.ct;
    kept.push_back(pr);
  }
  n_.manual_pairs = kept;
  n_.solution.reset();
  n_.message = "CT marker " + std::to_string(index + 1) + " removed.";
}

void NhpController::add_ct_marker(const std::optional<Eigen::Vector3f>& cursor_mm) {
  if (!cursor_mm) {
    n_.message = "Click the marker's centre on a slice first (the cursor), then add it.";
    return;
  }
  nhp::CtMarker m;
  m.centre_ct_mm = cursor_mm->cast<double>();
  m.score = 1;  // placed by the user
  n_.ct_markers.push_back(m);
  n_.solution.reset();
  n_.message = "CT marker " + std::to_string(n_.ct_markers.size()) + " added at the cursor.";
}

void NhpController::pair_selected(int ct_index) {
  if (n_.selected_marker < 0 || size_t(n_.selected_marker) >= n_.photo_markers.size() || ct_index < 0 ||
      size_t(ct_index) >= n_.ct_markers.size())
    return;
  // One partner each way: a new pair replaces any that used either marker.
  std::vector<nhp::MarkerPair> kept;
  for (const auto& pr : n_.manual_pairs)
    if (pr.photo != n_.selected_marker && pr.ct != ct_index) kept.push_back(pr);
  nhp::MarkerPair pr;
  pr.photo = n_.selected_marker;
  pr.ct = ct_index;
  kept.push_back(pr);
  n_.manual_pairs = kept;
  n_.use_manual_pairs = true;
  n_.solution.reset();
}

const char* nhp_step_name(NhpStep step) {
  switch (step) {
    case NhpStep::Photo: return "Photo";
    case NhpStep::Markers: return "Markers";
    case NhpStep::Solve: return "Solve";
    case NhpStep::Apply: return "Apply";
  }
  return "";
}

std::array<bool, kNhpStepCount> nhp_steps_done(const NhpState& n, bool case_in_nhp) {
  std::array<bool, kNhpStepCount> d{};
  d[size_t(NhpStep::Photo)] = n.photo && n.camera;
  d[size_t(NhpStep::Markers)] = n.photo_markers.size() >= 4 && n.ct_markers.size() >= 4;
  d[size_t(NhpStep::Solve)] = n.solution.has_value();
  d[size_t(NhpStep::Apply)] = case_in_nhp;
  return d;
}

NhpStep suggested_nhp_step(const std::array<bool, kNhpStepCount>& done) { return first_step_not_done<NhpStep>(done); }

}  // namespace og::app
