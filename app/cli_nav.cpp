// orthoguide register: paired-fiducial registration of tracker-frame points (or a registration
// body's marker-frame fiducials) onto CT points, read from "name,x,y,z" CSV files and paired by
// name; prints FRE, residuals, T_ct_tracker (or T_ct_maxR) and the predicted TRE at targets.
// orthoguide pivot / regbody / devices: pivot calibration from a recording, the registration body's
// preoperative measurement, and the USB-serial adapters. The algorithms live in og_navigation.
#include "cli_nav.h"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <algorithm>
#include <chrono>
#include <set>
#include <thread>
#include <iostream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli.h"
#include "engine/error.h"
#include "engine/file_io.h"
#include "navigation/chain_files.h"
#include "navigation/fiducials.h"
#include "navigation/guidance_session.h"
#include "navigation/recording.h"
#include "navigation/registration.h"
#include "navigation/registration_body.h"
#include "navigation/usb_devices.h"

namespace og::app {

namespace {

using og::cli::UsageError;

using og::nav::NamedPoint;
using og::nav::read_points_csv;

std::string fixed(double v, int prec) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", prec, v);
  return buf;
}

}  // namespace

int cmd_register(int argc, char** argv) {
  const auto a = og::cli::parse(argc, argv, 2, {"json"}, {"ct", "tracker", "body", "exclude", "targets", "out"});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  const auto ct_path = a.value("ct"), trk_arg = a.value("tracker"), body_arg = a.value("body");
  if (!ct_path || ct_path->empty()) throw UsageError("needs --ct FID_CT.csv (fiducials in the CT frame: name,x,y,z mm)");
  if (trk_arg && body_arg) throw UsageError("give --tracker or --body, not both");
  if (body_arg && body_arg->empty()) throw UsageError("--body needs a file name (BODY.json from orthoguide regbody)");
  if (!body_arg && (!trk_arg || trk_arg->empty()))
    throw UsageError("needs --tracker FID_TRK.csv (the same fiducials in the tracker frame) or --body BODY.json");
  if (const auto out = a.value("out"); out && out->empty()) throw UsageError("--out needs a file name");
  const bool with_body = body_arg.has_value();
  const std::string& trk_path = with_body ? *body_arg : *trk_arg;
  const auto ct = read_points_csv(*ct_path);
  std::vector<NamedPoint> trk;
  std::string marker_tool;
  if (with_body) {
    const auto body = og::nav::read_registration_body(*body_arg);
    marker_tool = body.marker_tool;
    for (const auto& f : body.fiducials) trk.push_back({f.name, f.p_marker_mm});
  } else {
    trk = read_points_csv(trk_path);
  }
  const std::string exclude = a.value("exclude").value_or("");
  if (!exclude.empty() && std::none_of(ct.begin(), ct.end(), [&](const NamedPoint& p) { return p.name == exclude; }))
    throw UsageError("--exclude: no fiducial named '" + exclude + "' in " + *ct_path);
  std::vector<NamedPoint> targets;
  if (const auto tp = a.value("targets")) targets = read_points_csv(*tp);

  // The guidance session's registration: paired by name, missing and extra names refused.
  og::nav::GuidanceSession session;
  const og::nav::RegistrationState* st = nullptr;
  try {
    st = &session.register_named_points(ct, trk, with_body, marker_tool, trk_path, exclude, *ct_path);
  } catch (const og::nav::FiducialMismatch& e) {
    throw og::IoError(trk_path, e.what());
  } catch (const og::ArgumentError& e) {
    throw og::IoError(*ct_path, e.what());
  }
  og::nav::RegistrationResult r = st->result;
  const og::nav::NamedRegistration& fit = *st->fit;
  r.ct_fiducials_file = *ct_path;
  r.moving_file = trk_path;
  try {
    r.targets = session.predicted_tre_at(targets);
  } catch (const og::ArgumentError& e) {
    throw og::IoError(*a.value("targets"), e.what());
  }
  if (const auto out = a.value("out")) og::nav::write_registration_result(*out, r);
  if (a.flag("json")) {
    std::cout << og::nav::format_registration_result(r);
    return 0;
  }
  const char* const T_name = with_body ? "T_ct_maxR" : "T_ct_tracker";
  const Eigen::Isometry3d& T = fit.fit.T_ct_tracker;
  const std::size_t worst = fit.fit.worst_index;
  std::cout << "registration of " << fit.used() << " fiducials"
            << (fit.excluded.empty() ? std::string() : std::string(" (excluded: ").append(fit.excluded).append(")"))
            << "\nFRE (RMS): " << fixed(fit.fit.fre_rms_mm, 3) << " mm   FLE estimate: " << fixed(fit.fle_rms_mm, 3) << " mm\n"
            << "residuals, mm:\n";
  for (std::size_t i = 0; i < fit.names.size(); ++i)
    std::cout << "  " << fit.names[i] << "  " << fixed(fit.fit.residual_mm[i], 3) << (fit.names[i] == fit.excluded ? "  (excluded)" : "")
              << (i == worst ? "  (worst)" : "") << "\n";
  std::cout << "worst fiducial: " << fit.names[worst] << " (" << fixed(fit.fit.residual_mm[worst], 3) << " mm)\n"
            << T_name << (with_body ? std::string(" (CT from marker '").append(marker_tool).append("' at registration)") : std::string())
            << ":\n";
  for (int row = 0; row < 4; ++row) {
    std::cout << " ";
    for (int c = 0; c < 4; ++c) std::cout << " " << fixed(T.matrix()(row, c), c == 3 ? 3 : 6);
    std::cout << "\n";
  }
  if (!r.targets.empty()) {
    std::cout << "predicted TRE, mm:\n";
    for (const auto& t : r.targets) std::cout << "  " << t.name << "  " << fixed(t.predicted_tre_mm, 3) << "\n";
  }
  if (const auto out = a.value("out")) std::cout << "written: " << *out << "\n";
  return 0;
}

int cmd_pivot(int argc, char** argv) {
  const auto a = og::cli::parse(argc, argv, 2, {"json"}, {"recording", "tool", "out"});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  const auto rec_path = a.value("recording"), tool = a.value("tool");
  if (!rec_path || rec_path->empty()) throw UsageError("needs --recording REC.jsonl (the probe pivoting in a divot)");
  if (!tool || tool->empty()) throw UsageError("needs --tool NAME (the probe's tool name in the recording)");
  if (const auto out = a.value("out"); out && out->empty()) throw UsageError("--out needs a file name");
  const auto rec = og::nav::read_recording(*rec_path);
  std::vector<Eigen::Isometry3d> poses;
  for (const auto& s : rec.samples)
    if (s.status == og::nav::ToolStatus::Ok && s.name() == *tool) {
      Eigen::Isometry3d T;
      T.matrix() = s.T_tracker_tool_matrix();
      poses.push_back(T);
    }
  if (poses.empty()) throw og::IoError(*rec_path, std::string("no ok samples of tool '").append(*tool).append("'"));
  og::nav::PivotResult r;
  try {
    r = og::nav::pivot_calibration(poses);
  } catch (const og::ArgumentError& e) {
    throw og::IoError(*rec_path, std::string("tool '").append(*tool).append("': ").append(e.what()));
  }
  double worst = 0.0;
  for (double d : r.residual_mm) worst = std::max(worst, d);
  if (const auto out = a.value("out")) og::nav::write_probe_tip(*out, *tool, r, poses.size(), *rec_path);
  if (a.flag("json")) {
    std::cout << og::nav::format_probe_tip(*tool, r, poses.size(), *rec_path);
    return 0;
  }
  auto v3 = [](const Eigen::Vector3d& v) { return fixed(v.x(), 3) + " " + fixed(v.y(), 3) + " " + fixed(v.z(), 3); };
  std::cout << "pivot calibration of '" << *tool << "' from " << poses.size() << " poses\n"
            << "tip (tool frame), mm:      " << v3(r.tip_probe_mm) << "\n"
            << "pivot (tracker frame), mm: " << v3(r.pivot_tracker_mm) << "\n"
            << "RMS: " << fixed(r.rms_mm, 3) << " mm   max: " << fixed(worst, 3) << " mm\n";
  if (const auto out = a.value("out")) std::cout << "written: " << *out << "\n";
  return 0;
}

int cmd_regbody(int argc, char** argv) {
  // --point may repeat: take those out, then parse the rest strictly.
  const std::vector<std::string> valued = {"marker", "probe", "tip", "max-spread-mm", "out"};
  std::vector<std::string> points;
  std::vector<char*> rest(argv, argv + 2);
  for (int i = 2; i < argc; ++i) {
    const std::string s = argv[i];
    if (s == "--point") {
      if (i + 1 >= argc) throw UsageError("--point needs a value NAME=REC.jsonl");
      points.push_back(argv[++i]);
    } else if (s.rfind("--point=", 0) == 0) {
      points.push_back(s.substr(8));
    } else {
      rest.push_back(argv[i]);
      bool takes_value = false;
      for (const auto& v : valued) takes_value = takes_value || s == "--" + v;
      if (takes_value && i + 1 < argc) rest.push_back(argv[++i]);
    }
  }
  const auto a = og::cli::parse(static_cast<int>(rest.size()), rest.data(), 2, {"json"}, valued);
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  const auto marker = a.value("marker"), probe = a.value("probe"), tip_path = a.value("tip"), out = a.value("out");
  if (!marker || marker->empty()) throw UsageError("needs --marker TOOL (the registration body's marker)");
  if (!probe || probe->empty()) throw UsageError("needs --probe TOOL (the pivot-calibrated probe)");
  if (*marker == *probe) throw UsageError("--marker and --probe name the same tool '" + *marker + "'");
  if (!tip_path || tip_path->empty()) throw UsageError("needs --tip TIP.json (from orthoguide pivot --out)");
  if (!out || out->empty()) throw UsageError("needs --out BODY.json");
  if (points.empty()) throw UsageError("needs --point NAME=REC.jsonl, one per fiducial");
  og::nav::FiducialMeasureOptions opt;
  if (const auto m = a.number("max-spread-mm", 1e-3, 100.0)) opt.max_spread_mm = *m;
  std::vector<std::pair<std::string, std::string>> named;
  std::set<std::string> seen;
  for (const auto& p : points) {
    const auto eq = p.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == p.size())
      throw UsageError("--point needs NAME=REC.jsonl, got '" + p + "'");
    const std::string name = p.substr(0, eq);
    if (!seen.insert(name).second) throw UsageError("--point: fiducial '" + name + "' given twice");
    named.emplace_back(name, p.substr(eq + 1));
  }
  og::nav::RegistrationBody body;
  body.marker_tool = *marker;
  body.probe_tool = *probe;
  body.tip_probe_mm = og::nav::read_probe_tip_for(*tip_path, *probe).tip_probe_mm;
  for (const auto& [name, rec_path] : named) {
    const auto rec = og::nav::read_recording(rec_path);
    try {
      body.fiducials.push_back(og::nav::measure_body_fiducial(rec.samples, *marker, *probe, body.tip_probe_mm, name, opt));
    } catch (const og::ArgumentError& e) {
      throw og::IoError(rec_path, e.what());
    }
  }
  og::nav::write_registration_body(*out, body);
  if (a.flag("json")) {
    std::cout << og::read_whole_file(*out);
    return 0;
  }
  std::cout << "registration body: marker '" << *marker << "', probe '" << *probe << "', " << body.fiducials.size()
            << " fiducials (marker frame, mm)\n";
  for (const auto& f : body.fiducials)
    std::cout << "  " << f.name << "  " << fixed(f.p_marker_mm.x(), 3) << " " << fixed(f.p_marker_mm.y(), 3) << " "
              << fixed(f.p_marker_mm.z(), 3) << "   spread " << fixed(f.rms_mm, 3) << " mm RMS over " << f.frames << " frames\n";
  std::cout << "written: " << *out << "\n";
  return 0;
}

namespace {

nlohmann::json usb_json(const og::nav::UsbDevice& d) {
  return {{"bus", d.bus},
          {"address", d.address},
          {"id", og::nav::usb_id_string(d.vendor_id, d.product_id)},
          {"description", d.description},
          {"tty", d.tty.empty() ? nlohmann::json(nullptr) : nlohmann::json(d.tty)}};
}

std::string usb_line(const og::nav::UsbDevice& d) {
  return std::string(og::nav::usb_id_string(d.vendor_id, d.product_id)).append("  bus ").append(std::to_string(d.bus))
      .append(" address ").append(std::to_string(d.address)).append("  ").append(d.tty.empty() ? "(no tty)" : d.tty)
      .append("  ").append(d.description);
}

}  // namespace

int cmd_devices(int argc, char** argv) {
  const auto a = og::cli::parse(argc, argv, 2, {"json"}, {"watch"});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  const bool json = a.flag("json");
  if (const auto watch_s = a.number("watch", 0.1, 86400.0)) {
    std::mutex out_mutex;
    og::nav::UsbWatcher w([&](const og::nav::UsbEvent& e) {
      std::lock_guard<std::mutex> lock(out_mutex);
      if (json) {
        auto j = usb_json(e.device);
        j["event"] = e.plugged ? "plugged" : "unplugged";
        std::cout << j.dump() << std::endl;
      } else {
        std::cout << (e.plugged ? "plugged    " : "unplugged  ") << usb_line(e.device) << std::endl;
      }
    });
    if (!json) std::cout << "watching USB-serial adapters for " << fixed(*watch_s, 1) << " s ("
                         << (w.uses_hotplug() ? "hotplug" : "polling") << ")" << std::endl;
    std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<long long>(*watch_s * 1000.0)));
    if (const auto err = w.last_error(); !err.empty()) std::cerr << "orthoguide devices: " << err << "\n";
    return 0;
  }
  const auto devs = og::nav::list_usb_serial_devices();
  if (json) {
    nlohmann::json j = {{"devices", nlohmann::json::array()}};
    for (const auto& d : devs) j["devices"].push_back(usb_json(d));
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  if (devs.empty()) std::cout << "no USB-serial tracker adapters connected\n";
  for (const auto& d : devs) std::cout << usb_line(d) << "\n";
  return 0;
}

}  // namespace og::app
