// NHP mode in the window: the photograph and the markers, solved on the worker with og_nhp; the
// result becomes a `frame nhp` plan operation, so planning's axes and the views follow it.
#include <algorithm>
#include <cmath>

#include "engine/error.h"
#include "nhp/calibration.h"
#include "session.h"

namespace og::app {

nhp::CameraModel Session::nhp_camera() const {
  const NhpState& n = state_.nhp;
  if (!n.photo) throw ArgumentError("load the photograph first");
  if (!n.camera_file.empty()) {
    nhp::CameraModel c = nhp::read_camera_json(n.camera_file);
    if (c.width_px != n.photo->width || c.height_px != n.photo->height)
      throw ArgumentError("the calibration is for photographs of another size");
    return c;
  }
  std::optional<double> f_px, focal, sensor;
  if (n.f_px > 0) f_px = double(n.f_px);
  else {
    focal = double(n.focal_mm);
    sensor = double(n.sensor_mm);
  }
  return nhp::camera_for_photo(n.photo_loaded, n.photo->width, n.photo->height, f_px, focal, sensor);
}

void Session::nhp_load_photo(const std::string& path) {
  NhpState& n = state_.nhp;
  if (path.empty()) {
    n.message = "Type the photograph's file first.";
    return;
  }
  start_job("Reading the photograph", [this, path](Progress&) {
    try {
      auto img = std::make_shared<const Image>(nhp::read_photo(path));
      post([this, img, path] {
        NhpState& s = state_.nhp;
        s.photo = img;
        s.photo_loaded = path;
        s.photo_markers.clear();
        s.solution.reset();
        s.selected_marker = -1;
        char b[160];
        std::snprintf(b, sizeof b, "Photograph %d x %d px. Detect the markers next.", img->width, img->height);
        s.message = b;
      });
    } catch (const std::exception& e) {
      const std::string msg = e.what();
      post([this, msg] { state_.nhp.message = "Not loaded: " + msg; });
    }
  });
}

void Session::nhp_detect() {
  NhpState& n = state_.nhp;
  if (!n.photo || !state_.case_data.volume) {
    n.message = n.photo ? "Open the CT first." : "Load the photograph first.";
    return;
  }
  auto photo = n.photo;
  auto volume = state_.case_data.volume;
  start_job("Finding the markers", [this, photo, volume](Progress& progress) {
    try {
      auto pm = nhp::detect_photo_markers(*photo);
      progress.set(0.5f);
      auto cm = nhp::detect_ct_markers(*volume);
      post([this, pm, cm] {
        NhpState& s = state_.nhp;
        s.photo_markers = pm;
        s.ct_markers = cm;
        s.solution.reset();
        s.message = std::to_string(pm.size()) + " markers in the photograph, " + std::to_string(cm.size()) +
                    " in the CT. Correct them if needed, then Solve.";
      });
    } catch (const std::exception& e) {
      const std::string msg = e.what();
      post([this, msg] { state_.nhp.message = "Detection failed: " + msg; });
    }
  });
}

void Session::nhp_solve() {
  NhpState& n = state_.nhp;
  nhp::CameraModel cam;
  try {
    cam = nhp_camera();
  } catch (const std::exception& e) {
    n.message = std::string("Camera: ") + e.what();
    return;
  }
  auto pm = n.photo_markers;
  auto cm = n.ct_markers;
  nhp::NhpSolveOptions opt;
  if (n.use_manual_pairs) {
    if (n.manual_pairs.size() < 4) {
      n.message = "Pair at least 4 markers by hand (select a photo marker, choose its CT marker), or untick 'use my pairing'.";
      return;
    }
    opt.manual_pairs = n.manual_pairs;
  }
  start_job("Solving the head position", [this, pm, cm, cam, opt](Progress&) {
    try {
      auto sol = nhp::solve_nhp(pm, cm, cam, opt);
      post([this, sol] {
        state_.nhp.solution = sol;
        state_.nhp.message = sol.message;
      });
    } catch (const std::exception& e) {
      const std::string msg = e.what();
      post([this, msg] { state_.nhp.message = "Not solved: " + msg; });
    }
  });
}

void Session::nhp_apply() {
  NhpState& n = state_.nhp;
  if (!n.solution) {
    n.message = "Solve first.";
    return;
  }
  plan::OpFrame f;
  f.nhp = true;
  // Rounded to 1e-9 (a readable script line); still a rotation to far better than 1e-6.
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) f.R_anat_ct(i, j) = std::round(n.solution->R_nhp_ct(i, j) * 1e9) / 1e9;
  plan_push(f);
  n.message = "Applied: the case's axes are the natural head position's (a 'frame nhp' line in the plan).";
}

void Session::nhp_photo_click(const Eigen::Vector2d& p_px) {
  NhpState& n = state_.nhp;
  if (n.tool == NhpState::Tool::Add) {
    nhp::PhotoMarker m;
    m.centre_px = p_px;
    m.radius_px = 6;
    m.score = 1;  // placed by the user
    n.photo_markers.push_back(m);
    n.selected_marker = int(n.photo_markers.size()) - 1;
    n.tool = NhpState::Tool::None;
    n.solution.reset();
    return;
  }
  if (n.tool == NhpState::Tool::Move && n.selected_marker >= 0 && size_t(n.selected_marker) < n.photo_markers.size()) {
    n.photo_markers[size_t(n.selected_marker)].centre_px = p_px;
    n.tool = NhpState::Tool::None;
    n.solution.reset();
    return;
  }
  // Select the nearest marker within 30 px.
  n.selected_marker = -1;
  double best = 30.0;
  for (size_t i = 0; i < n.photo_markers.size(); ++i) {
    const double d = (n.photo_markers[i].centre_px - p_px).norm();
    if (d < best) {
      best = d;
      n.selected_marker = int(i);
    }
  }
}

void Session::nhp_delete_selected() {
  NhpState& n = state_.nhp;
  if (n.selected_marker < 0 || size_t(n.selected_marker) >= n.photo_markers.size()) return;
  const int gone = n.selected_marker;
  n.photo_markers.erase(n.photo_markers.begin() + gone);
  // The pairing follows the renumbering.
  std::vector<nhp::MarkerPair> kept;
  for (auto pr : n.manual_pairs) {
    if (pr.photo == gone) continue;
    if (pr.photo > gone) --pr.photo;
    kept.push_back(pr);
  }
  n.manual_pairs = kept;
  n.selected_marker = -1;
  n.solution.reset();
}

void Session::nhp_delete_ct_marker(int index) {
  NhpState& n = state_.nhp;
  if (index < 0 || size_t(index) >= n.ct_markers.size()) return;
  n.ct_markers.erase(n.ct_markers.begin() + index);
  std::vector<nhp::MarkerPair> kept;
  for (auto pr : n.manual_pairs) {
    if (pr.ct == index) continue;
    if (pr.ct > index) --pr.ct;
    kept.push_back(pr);
  }
  n.manual_pairs = kept;
  n.solution.reset();
  n.message = "CT marker " + std::to_string(index + 1) + " removed.";
}

void Session::nhp_add_ct_marker_at_cursor() {
  NhpState& n = state_.nhp;
  if (!state_.view.cursor_mm) {
    n.message = "Click the marker's centre on a slice first (the cursor), then add it.";
    return;
  }
  nhp::CtMarker m;
  m.centre_ct_mm = state_.view.cursor_mm->cast<double>();
  m.score = 1;  // placed by the user
  n.ct_markers.push_back(m);
  n.solution.reset();
  n.message = "CT marker " + std::to_string(n.ct_markers.size()) + " added at the cursor.";
}

void Session::nhp_pair_selected(int ct_index) {
  NhpState& n = state_.nhp;
  if (n.selected_marker < 0 || size_t(n.selected_marker) >= n.photo_markers.size() || ct_index < 0 ||
      size_t(ct_index) >= n.ct_markers.size())
    return;
  // One partner each way: a new pair replaces any that used either marker.
  std::vector<nhp::MarkerPair> kept;
  for (const auto& pr : n.manual_pairs)
    if (pr.photo != n.selected_marker && pr.ct != ct_index) kept.push_back(pr);
  nhp::MarkerPair pr;
  pr.photo = n.selected_marker;
  pr.ct = ct_index;
  kept.push_back(pr);
  n.manual_pairs = kept;
  n.use_manual_pairs = true;
  n.solution.reset();
}

}  // namespace og::app
