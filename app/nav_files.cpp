// Navigate mode's controller, its files and devices: the settings file remembering the typed
// source, the USB listing, the session recording and its event log, and the plan, registration,
// registration body, probe tip and CT fiducial files, read through the I/O runner (the window's
// background I/O thread) and applied on the UI thread.
#include <ctime>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "engine/error.h"
#include "engine/file_io.h"
#include "navigation/chain_files.h"
#include "navigation/fiducials.h"
#include "navigation/registration_body.h"
#include "planning/plan_export.h"
#include "nav_controller.h"

namespace og::app {

std::string default_nav_settings_path(const char* xdg_config_home, const char* home) {
  if (xdg_config_home && *xdg_config_home) return std::string(xdg_config_home).append("/orthoguide/navigate.json");
  if (home && *home) return std::string(home).append("/.config/orthoguide/navigate.json");
  return "";
}

void NavController::use_settings(const std::string& path) {
  NavState& n = n_;
  n.settings_path = path;
  if (path.empty() || !std::filesystem::exists(path)) return;
  try {
    const nav::NavSettings s = nav::parse_nav_settings(read_whole_file(path), path);
    if (s.source) n.source_text = *s.source;
    if (s.tools) n.tool_names_text = *s.tools;
  } catch (const std::exception& e) {
    n.message = std::string("Settings ignored: ").append(e.what());
  }
}

void NavController::save_settings() {
  if (n_.settings_path.empty()) return;
  io_([this, path = n_.settings_path, text = nav::format_nav_settings({n_.source_text, n_.tool_names_text})]() -> std::function<void()> {
    try {
      const std::filesystem::path dir = std::filesystem::path(path).parent_path();
      if (!dir.empty()) std::filesystem::create_directories(dir);
      write_file_atomic(path, text);
      return nullptr;
    } catch (const std::exception& e) {
      const std::string msg = std::string("Settings not saved: ").append(path).append(": ").append(e.what());
      return [this, msg] { n_.message = msg; };
    }
  });
}

void NavController::refresh_usb() {
  n_.usb_listed = true;
  io_([this] {
    std::vector<nav::UsbDevice> devices;
    std::string message;
    try {
      devices = nav::list_usb_serial_devices();
      if (devices.empty()) message = "no USB-serial adapter found";
    } catch (const std::exception& e) {
      message = std::string("USB not listed: ").append(e.what());
    }
    return std::function<void()>([this, devices = std::move(devices), message] {
      n_.usb_devices = devices;
      n_.usb_message = message;
    });
  });
}

bool NavController::start_recording() {
  NavState& n = n_;
  if (!n.recording_folder.empty()) return true;
  if (n.record_root.empty()) {
    n.message = "Not recording: no session folder set.";
    return false;
  }
  try {
    const std::time_t t = std::time(nullptr);
    std::tm tm{};
    localtime_r(&t, &tm);
    char stamp[32];
    std::strftime(stamp, sizeof stamp, "session-%Y%m%d-%H%M%S", &tm);
    std::filesystem::path folder = std::filesystem::path(n.record_root) / stamp;
    for (int k = 2; std::filesystem::exists(folder); ++k)
      folder = std::filesystem::path(n.record_root) / std::string(stamp).append("-").append(std::to_string(k));
    std::filesystem::create_directories(folder);
    const std::string description = n.guidance.source() ? n.guidance.source()->description()
                                                        : std::string(n.guidance.any_sample() ? "test samples" : "none");
    recorder_ = std::make_unique<nav::RecordingWriter>((folder / "samples.ogrec").string(), description);
    events_ = std::make_unique<nav::LineWriter>((folder / "events.jsonl").string());
    n.recording_folder = folder.string();
    n.recorded_samples = 0;
    n.recorded_events = 0;
    event("recording_started", {{"source", description}});
    n.message = "Recording to " + n.recording_folder;
    return true;
  } catch (const std::exception& e) {
    recorder_.reset();
    events_.reset();
    n.recording_folder.clear();
    n.message = std::string("Not recording: ").append(e.what());
    return false;
  }
}

void NavController::stop_recording() {
  NavState& n = n_;
  if (n.recording_folder.empty()) return;
  event("recording_stopped", {{"samples", n.recorded_samples}});
  try {
    if (recorder_) recorder_->close();
  } catch (const std::exception& e) {
    n.message = std::string("Recording not closed cleanly: ").append(e.what());
  }
  try {
    if (events_) events_->close();
  } catch (const std::exception& e) {
    n.message = std::string("Events not closed cleanly: ").append(e.what());
  }
  recorder_.reset();
  events_.reset();
  n.message = "Recorded " + std::to_string(n.recorded_samples) + " samples to " + n.recording_folder;
  n.recording_folder.clear();
}

void NavController::event(const std::string& name) { event(name, nlohmann::json::object()); }

void NavController::event(const std::string& name, const nlohmann::json& details) {
  NavState& n = n_;
  if (!events_) return;
  nlohmann::json j = {{"host_time_ns", now_ns()}, {"event", name}};
  for (auto it = details.begin(); it != details.end(); ++it) j[it.key()] = it.value();
  try {
    events_->write_line(j.dump());
  } catch (const std::exception& e) {
    n.message = std::string("Events not written: ").append(e.what());
    events_.reset();
    return;
  }
  ++n.recorded_events;
}

void NavController::record(const nav::TrackerSample& s) {
  if (!recorder_) return;
  try {
    recorder_->write(s);
    ++n_.recorded_samples;
  } catch (const std::exception& e) {
    n_.message = std::string("Recording stopped: ").append(e.what());
    recorder_.reset();
  }
}

void NavController::load_plan(const std::string& path) {
  io_([this, path]() -> std::function<void()> {
    try {
      auto p = std::make_shared<plan::NavigationPlan>(plan::read_navigation_plan(path));
      return [this, p, path] { set_plan(std::move(*p), path); };
    } catch (const std::exception& e) {
      const std::string msg = std::string("Plan not loaded: ").append(e.what());
      return [this, msg] { n_.message = msg; };
    }
  });
}

void NavController::load_registration(const std::string& path) {
  io_([this, path]() -> std::function<void()> {
    try {
      auto r = std::make_shared<nav::RegistrationResult>(nav::read_registration_result(path));
      return [this, r, path] { set_registration(std::move(*r), path); };
    } catch (const std::exception& e) {
      const std::string msg = std::string("Registration not loaded: ").append(e.what());
      return [this, msg] { n_.message = msg; };
    }
  });
}

void NavController::register_body(const std::string& body_path, const std::string& ct_path) {
  struct Files {
    nav::RegistrationBody body;
    std::vector<nav::NamedPoint> ct;
  };
  io_([this, body_path, ct_path]() -> std::function<void()> {
    try {
      auto f = std::make_shared<Files>(Files{nav::read_registration_body(body_path), nav::read_points_csv(ct_path)});
      return [this, f, body_path, ct_path] {
        NavState& n = n_;
        std::vector<nav::NamedPoint> moving;
        for (const nav::BodyFiducial& b : f->body.fiducials) moving.push_back({b.name, b.p_marker_mm});
        try {
          n.guidance.register_named_points(f->ct, moving, true, f->body.marker_tool,
                                           std::string(body_path).append(" + ").append(ct_path), "", ct_path);
        } catch (const std::exception& e) {
          n.message = std::string("Registration not made: ").append(body_path).append(": ").append(e.what());
          return;
        }
        take_events();
        n.confirm_intermediate = false;
        n.message = "Registration made. Next: " + n.guidance.next_step() + ".";
      };
    } catch (const std::exception& e) {
      const std::string msg = std::string("Registration not made: ").append(e.what());
      return [this, msg] { n_.message = msg; };
    }
  });
}

void NavController::collect_start() {
  struct Files {
    nav::ProbeTip tip;
    std::vector<nav::NamedPoint> ct;
  };
  io_([this, tip_path = n_.tip_path, ct_path = n_.ct_fiducials_path]() -> std::function<void()> {
    try {
      auto f = std::make_shared<Files>(Files{nav::read_probe_tip(tip_path), nav::read_points_csv(ct_path)});
      return [this, f] {
        NavState& n = n_;
        try {
          n.guidance.start_collection(f->tip, f->ct);
        } catch (const std::exception& e) {
          n.message = std::string("Collection not started: ").append(e.what());
          return;
        }
        const nav::ProbeCollection& c = *n.guidance.collection();
        n.message = std::string("Collecting ").append(std::to_string(c.ct.size())).append(" fiducials with '").append(c.probe_tool)
                        .append(c.reference_tool.empty() ? "' in the tracker frame" : std::string("' relative to '").append(c.reference_tool).append("'"));
      };
    } catch (const std::exception& e) {
      const std::string msg = std::string("Collection not started: ").append(e.what());
      return [this, msg] { n_.message = msg; };
    }
  });
}

}  // namespace og::app
