// orthoguide tracker-sim, track and guide (docs/cli.md, docs/navigation.md).
#include "cli_track.h"

#include <signal.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "cli.h"
#include "engine/error.h"
#include "engine/file_io.h"
#include "engine/transform_json.h"
#include "navigation/chain_files.h"
#include "navigation/guidance_session.h"
#include "navigation/recording.h"
#include "navigation/scenario.h"
#include "navigation/tracker_source.h"
#include "planning/plan_export.h"

namespace og::app {

namespace {

using og::cli::UsageError;
using nlohmann::json;

std::atomic<bool> g_stop{false};

extern "C" void on_stop_signal(int /*sig*/) { g_stop.store(true); }

/// SIGINT / SIGTERM set g_stop (the loops then finish cleanly, exit 0).
void install_stop_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

/// Seconds since `t0`.
double since_s(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// argv without its `--tool X` / `--tool=X` pairs, which are returned in order (repeatable option).
struct ToolArgs {
  std::vector<char*> rest;
  std::vector<std::string> tools;
};
ToolArgs split_tool_args(int argc, char** argv) {
  ToolArgs t;
  for (int i = 0; i < argc; ++i) {
    const std::string s = argv[i];
    if (s == "--tool") {
      if (i + 1 >= argc) throw UsageError("--tool needs a value");
      t.tools.emplace_back(argv[++i]);
    } else if (s.rfind("--tool=", 0) == 0) {
      t.tools.push_back(s.substr(7));
    } else {
      t.rest.push_back(argv[i]);
    }
  }
  return t;
}

/// --tool NAME / NAME=FILE.rom into SourceOptions.
void add_tools(const std::vector<std::string>& tools, og::nav::SourceOptions& options) {
  for (const std::string& t : tools) {
    const auto eq = t.find('=');
    const std::string name = t.substr(0, eq);
    if (name.empty() || name.size() > 31) throw UsageError("--tool '" + t + "': the name must have 1 to 31 bytes");
    if (eq == std::string::npos) {
      options.tool_names.push_back(name);  // a wired tool / a device name, in port order
    } else {
      const std::string rom = t.substr(eq + 1);
      if (rom.empty()) throw UsageError("--tool '" + t + "': empty .rom path after '='");
      options.rom_files.emplace_back(name, rom);  // a passive tool: its handle is named by the load
    }
  }
}

/// The parsed --source, with ArgumentError turned into a usage error naming the option.
og::nav::SourceSpec source_arg(const og::cli::Args& a) {
  const auto v = a.value("source");
  if (!v) throw UsageError("--source SPEC is required (ndi-serial:DEVICE, ndi-tcp:HOST[:PORT], igtl:HOST[:PORT], replay:FILE)");
  try {
    return og::nav::parse_source_spec(*v);
  } catch (const og::ArgumentError& e) {
    throw UsageError(std::string("--source: ").append(e.what()));
  }
}

/// --igtl-resolution-ms MS: the OpenIGTLink tracking-data resolution asked for (0 = do not ask).
int igtl_resolution_arg(const og::cli::Args& a) {
  if (!a.value("igtl-resolution-ms")) return og::nav::kIgtlDefaultResolutionMs;
  const double ms = *a.number("igtl-resolution-ms", 0, 10000);
  if (ms != std::floor(ms)) throw UsageError("--igtl-resolution-ms needs a whole number of ms, got '" + *a.value("igtl-resolution-ms") + "'");
  return static_cast<int>(ms);
}

/// --frames N and --seconds S (at most one).
struct RunLimits {
  std::optional<std::uint64_t> frames;
  std::optional<double> seconds;
};
RunLimits run_limits(const og::cli::Args& a) {
  RunLimits l;
  if (a.flag("frames") || a.value("frames")) {
    const double n = *a.number("frames", 1, 1e12);
    if (n != std::floor(n)) throw UsageError("--frames needs a whole number, got '" + *a.value("frames") + "'");
    l.frames = static_cast<std::uint64_t>(n);
  }
  if (a.value("seconds")) l.seconds = *a.number("seconds", 0.001, 1e7);
  if (l.frames && l.seconds) throw UsageError("--frames and --seconds are exclusive");
  return l;
}


/// Reports changes of `src`'s state on stderr (with its last error): "connected, waiting for the
/// first sample" until one has arrived, then "tracking" (og::nav::source_state_text).
struct StateReporter {
  std::string last = og::nav::state_name(og::nav::SourceState::Idle);
  bool connected = false;
  void poll(const og::nav::TrackerSource& src, bool any_sample, const char* cmd) {
    const og::nav::SourceState s = src.state();
    if (s == og::nav::SourceState::Tracking) connected = true;
    const std::string text = og::nav::source_state_text(s, any_sample);
    if (text == last) return;
    last = text;
    std::string line = std::string("orthoguide ").append(cmd).append(": ").append(src.description()).append(": ").append(text);
    const std::string err = src.last_error();
    if (!err.empty() && s != og::nav::SourceState::Tracking) line.append(" (").append(err).append(")");
    std::cerr << line << "\n";
  }
};

/// True for a sample that repeats the last device frame of its tool (a BX poll within one camera frame).
struct FrameDedupe {
  std::map<std::string, std::uint64_t, std::less<>> last;
  bool repeated(const og::nav::TrackerSample& s) {
    if (s.device_frame == 0) return false;
    auto it = last.find(s.name());
    if (it != last.end() && it->second == s.device_frame) return true;
    last[std::string(s.name())] = s.device_frame;
    return false;
  }
};

const char* kConnectWait = "no sample arrived";

/// After one pass of a track / guide loop: go on, stop (time up or a replay drained), or give up
/// because nothing has connected within connect_limit_s.
enum class LoopStep { Continue, Stop, NothingConnected };
LoopStep loop_step(const og::nav::TrackerSource& src, std::size_t pending, const RunLimits& limits, double t_s, bool got_sample,
                   bool connected, double connect_limit_s) {
  if (limits.seconds && t_s >= *limits.seconds) return LoopStep::Stop;
  if (src.state() == og::nav::SourceState::Finished && pending == 0) return LoopStep::Stop;
  if (!got_sample && !connected && t_s >= connect_limit_s) return LoopStep::NothingConnected;
  return LoopStep::Continue;
}

/// "orthoguide CMD: SOURCE: no sample arrived within S s (last error)" on stderr; returns exit code 1.
int report_no_sample_text(const std::string& description, const std::string& err, const char* cmd, double waited_s) {
  std::cerr << "orthoguide " << cmd << ": " << description << ": " << kConnectWait << " within " << waited_s << " s"
            << (err.empty() ? "" : " (" + err + ")") << "\n";
  return 1;
}
int report_no_sample(const og::nav::TrackerSource& src, const char* cmd, double waited_s) {
  return report_no_sample_text(src.description(), src.last_error(), cmd, waited_s);
}

}  // namespace

// ---- tracker-sim ----------------------------------------------------------------------------------

int cmd_tracker_sim(int argc, char** argv) {
  const auto a = og::cli::parse(argc, argv, 2, {"ndi-pty"}, {"scenario", "ndi-tcp", "igtl", "seconds"});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional.front() + "'");
  const auto scenario_path = a.value("scenario");
  if (!scenario_path) throw UsageError("--scenario FILE is required");
  const int transports = int(a.flag("ndi-pty")) + int(a.value("ndi-tcp").has_value()) + int(a.value("igtl").has_value());
  if (transports != 1) throw UsageError("give exactly one of --ndi-pty, --ndi-tcp PORT, --igtl PORT");
  std::optional<double> seconds;
  if (a.value("seconds")) seconds = *a.number("seconds", 0.001, 1e7);
  og::nav::ScenarioTransport transport = og::nav::ScenarioTransport::NdiPty;
  std::uint16_t port = 0;
  if (a.value("ndi-tcp")) {
    transport = og::nav::ScenarioTransport::NdiTcp;
    port = static_cast<std::uint16_t>(*a.number("ndi-tcp", 0, 65535));
  } else if (a.value("igtl")) {
    transport = og::nav::ScenarioTransport::Igtl;
    port = static_cast<std::uint16_t>(*a.number("igtl", 0, 65535));
  }
  og::nav::Scenario scenario;
  try {
    scenario = og::nav::read_scenario(*scenario_path);
  } catch (const og::ArgumentError& e) {  // a bad file is a data error (exit 1), not a usage error
    std::string problem = e.what();
    const std::string prefix = *scenario_path + ": ";
    if (problem.rfind(prefix, 0) == 0) problem.erase(0, prefix.size());
    throw og::IoError(*scenario_path, problem);
  }
  og::nav::ScenarioRunner runner(std::move(scenario), transport, port);
  install_stop_signals();
  runner.start();
  std::cout << "listening on " << runner.where() << " (--source " << runner.source_spec() << ")" << std::endl;
  const auto t0 = std::chrono::steady_clock::now();
  while (!g_stop.load() && !(seconds && since_s(t0) >= *seconds))
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  runner.stop();
  return 0;
}

// ---- track ------------------------------------------------------------------------------------------

int cmd_track(int argc, char** argv) {
  ToolArgs ta = split_tool_args(argc, argv);
  const auto a = og::cli::parse(static_cast<int>(ta.rest.size()), ta.rest.data(), 2, {"json", "fast"},
                                {"source", "frames", "seconds", "record", "igtl-resolution-ms"});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional.front() + "'");
  const og::nav::SourceSpec spec = source_arg(a);
  const RunLimits limits = run_limits(a);
  og::nav::SourceOptions options;
  add_tools(ta.tools, options);
  options.replay_max_speed = a.flag("fast");
  options.igtl_request_tracking_data_ms = igtl_resolution_arg(a);
  const bool as_json = a.flag("json");
  std::unique_ptr<og::nav::TrackerSource> src = og::nav::open_source(spec, options);
  std::unique_ptr<og::nav::RecordingWriter> rec;
  if (const auto r = a.value("record")) {
    if (r->empty()) throw UsageError("--record needs a file name");
    rec = std::make_unique<og::nav::RecordingWriter>(*r, src->description());
  }
  install_stop_signals();
  // Nothing within this long = nothing connected (exit 1).
  const double connect_limit_s = limits.seconds ? *limits.seconds : 10.0;
  src->start();
  const auto t0 = std::chrono::steady_clock::now();
  StateReporter reporter;
  FrameDedupe dedupe;
  std::uint64_t lines = 0;
  bool got_sample = false;
  bool done = false;
  while (!done && !g_stop.load()) {
    og::nav::TrackerSample s;
    while (!done && src->samples().try_pop(s)) {
      got_sample = true;
      if (dedupe.repeated(s)) continue;
      if (rec) rec->write(s);
      if (as_json) {
        json j;
        j["tool"] = std::string(s.name());
        j["T_tracker_tool"] = og::matrix_to_json(s.T_tracker_tool_matrix());
        j["status"] = std::string(og::nav::status_name(s.status));
        j["device_frame"] = s.device_frame;
        j["device_time_s"] = s.device_time_s;
        j["host_time_ns"] = s.host_time_ns;
        std::cout << j.dump() << "\n";
      } else {
        const Eigen::Matrix4d m = s.T_tracker_tool_matrix();
        char buf[256];
        std::snprintf(buf, sizeof buf, "%-16s %-14s frame %8llu  t %10.3f s  x %9.2f  y %9.2f  z %9.2f mm",
                      std::string(s.name()).c_str(), std::string(og::nav::status_name(s.status)).c_str(),
                      static_cast<unsigned long long>(s.device_frame), s.device_time_s, m(0, 3), m(1, 3), m(2, 3));
        std::cout << buf << "\n";
      }
      ++lines;
      if (limits.frames && lines >= *limits.frames) done = true;
    }
    std::cout.flush();
    reporter.poll(*src, got_sample, "track");
    if (done) break;
    const LoopStep step = loop_step(*src, src->samples().size_approx(), limits, since_s(t0), got_sample, reporter.connected, connect_limit_s);
    if (step == LoopStep::Stop) break;
    if (step == LoopStep::NothingConnected) {
      src->stop();
      return report_no_sample(*src, "track", connect_limit_s);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  src->stop();
  if (rec) rec->close();
  if (!got_sample) return report_no_sample(*src, "track", since_s(t0));
  return 0;
}

// ---- guide -------------------------------------------------------------------------------------------

namespace {

json vec_json(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

const char* hold_kind_key(og::nav::HoldKind k) {
  switch (k) {
    case og::nav::HoldKind::RegistrationPose: return "registration_pose";
    case og::nav::HoldKind::InitialMaxilla: return "initial_maxilla";
    case og::nav::HoldKind::BothCaptures: return "both";
    case og::nav::HoldKind::Fiducial: return "fiducial";
    case og::nav::HoldKind::Measure: return "measure";
  }
  return "hold";
}

}  // namespace

int cmd_guide(int argc, char** argv) {
  ToolArgs ta = split_tool_args(argc, argv);
  const auto a = og::cli::parse(static_cast<int>(ta.rest.size()), ta.rest.data(), 2, {"json", "fast"},
                                {"plan", "registration", "source", "head", "maxilla", "segment", "calibration",
                                 "init-after-s", "save-calibration", "stale-ms", "frames", "seconds", "average-ms", "record",
                                 "igtl-resolution-ms"});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional.front() + "'");
  const auto plan_path = a.value("plan");
  if (!plan_path) throw UsageError("--plan NAVPLAN.json is required");
  const auto head_name = a.value("head");
  const auto maxilla_name = a.value("maxilla");
  if (!head_name || head_name->empty()) throw UsageError("--head TOOL is required");
  if (!maxilla_name || maxilla_name->empty()) throw UsageError("--maxilla TOOL is required");
  if (*head_name == *maxilla_name) throw UsageError("--head and --maxilla name the same tool '" + *head_name + "'");
  const og::nav::SourceSpec spec = source_arg(a);
  const RunLimits limits = run_limits(a);
  const double stale_ms = a.value("stale-ms") ? *a.number("stale-ms", 1, 60000) : 100.0;
  const double average_ms = a.value("average-ms") ? *a.number("average-ms", 0, 10000) : 500.0;
  std::optional<double> init_after_s;
  if (a.value("init-after-s")) init_after_s = *a.number("init-after-s", 0, 1e6);
  const auto cal_path = a.value("calibration");
  const auto reg_path = a.value("registration");
  if (cal_path && init_after_s) throw UsageError("--calibration and --init-after-s are exclusive");
  if (cal_path && a.value("save-calibration")) throw UsageError("--save-calibration needs a calibration captured from the stream, not --calibration");
  if (!cal_path && !reg_path) throw UsageError("--registration REG.json is required (unless --calibration CAL.json is given)");
  const bool as_json = a.flag("json");

  // The guidance session: the same rules as Navigate mode (navigation/guidance_session.h).
  og::nav::GuidanceOptions go;
  go.max_age_ns = static_cast<std::int64_t>(stale_ms * 1e6);
  go.hold.window_ns = static_cast<std::int64_t>(average_ms * 1e6);
  og::nav::GuidanceSession session(go);
  session.set_role(og::nav::Role::Head, *head_name);
  session.set_role(og::nav::Role::Maxilla, *maxilla_name);
  const std::string segment_arg = a.value("segment").value_or("");
  try {
    session.set_plan(og::plan::read_navigation_plan(*plan_path), segment_arg);
  } catch (const og::ArgumentError& e) {
    throw UsageError(std::string("--segment ").append(e.what()));
  }
  if (session.segment().empty())
    throw UsageError("--segment NAME is required: the plan has " + std::to_string(session.plan()->segments.size()) +
                     " segments and none is named 'maxilla'");
  if (cal_path) session.set_calibration(og::nav::read_chain_calibration(*cal_path));
  else session.set_registration(og::nav::read_registration_result(*reg_path), *reg_path);
  (void)session.take_events();

  og::nav::SourceOptions options;
  add_tools(ta.tools, options);
  if (options.tool_names.empty()) options.tool_names = {*head_name, *maxilla_name};
  options.replay_max_speed = a.flag("fast");
  options.igtl_request_tracking_data_ms = igtl_resolution_arg(a);
  std::unique_ptr<og::nav::TrackerSource> src = og::nav::open_source(spec, options);
  const og::nav::TrackerSource& source = *src;
  std::unique_ptr<og::nav::RecordingWriter> rec;
  if (const auto r = a.value("record")) {
    if (r->empty()) throw UsageError("--record needs a file name");
    rec = std::make_unique<og::nav::RecordingWriter>(*r, src->description());
  }

  install_stop_signals();
  const double connect_limit_s = limits.seconds ? *limits.seconds : 10.0;
  session.connect(std::move(src));
  const auto t0 = std::chrono::steady_clock::now();
  StateReporter reporter;
  std::uint64_t lines = 0;
  std::int64_t last_line_ns = og::nav::host_now_ns();
  std::optional<std::int64_t> registration_pose_ns;  // when the registration pose was captured
  bool got_sample = false, done = false, saved = false;
  const std::int64_t stale_ns = go.max_age_ns;

  const auto print = [&](const json& j) {
    std::cout << j.dump() << "\n";
    std::cout.flush();
  };
  // Capture events: stderr for people, a JSON line with --json (a run can be replayed from them).
  const auto report_events = [&]() {
    for (const og::nav::GuidanceEvent& e : session.take_events()) {
      if (e.kind == "capture_registration_pose" || e.kind == "capture_both") registration_pose_ns = e.host_time_ns;
      std::cerr << "orthoguide guide: " << e.message << "\n";
      if (as_json)
        print({{"event", e.kind}, {"message", e.message}, {"host_time_ns", e.host_time_ns}, {"samples", e.samples},
               {"frames", e.frames}, {"device_frames", {e.first_frame, e.last_frame}}, {"sd_mm", e.sd_mm}, {"drift_mm", e.drift_mm}});
    }
    if (session.chain() && !saved) {
      saved = true;
      if (const auto save = a.value("save-calibration")) og::nav::write_chain_calibration(*save, *session.calibration());
    }
  };
  // The captures, made from the stream: the registration pose as soon as both markers are in view
  // (with the initial maxilla from the same hold unless --init-after-s), then the initial maxilla
  // --init-after-s later. A refused hold (moved, out of view) is asked again.
  const auto auto_capture = [&](std::int64_t now) {
    if (cal_path || session.chain() || session.hold()) return;
    if (!session.current_pose(*head_name, now) || !session.current_pose(*maxilla_name, now)) return;
    og::nav::HoldKind kind;
    if (!session.registration_pose_captured()) kind = init_after_s ? og::nav::HoldKind::RegistrationPose : og::nav::HoldKind::BothCaptures;
    else if (init_after_s && registration_pose_ns && double(now - *registration_pose_ns) >= *init_after_s * 1e9)
      kind = og::nav::HoldKind::InitialMaxilla;
    else return;
    std::string why;
    if (!session.request_capture(kind, now, &why)) return;  // window 0: the newest frame was not usable; next sample
    if (as_json) print({{"event", "capture_requested"}, {"kind", hold_kind_key(kind)}, {"host_time_ns", now}, {"samples", session.samples_ingested()}});
    report_events();
  };

  const auto emit = [&](std::int64_t now) {
    const og::nav::GuidanceReading r = session.evaluate(now);
    json j;
    j["host_time_ns"] = now;
    j["samples"] = session.samples_ingested();
    j["valid"] = r.valid();
    if (!r.valid()) {
      j["reason"] = r.reason;
    } else {
      json pts = json::array();
      for (const auto& p : r.reading->points)
        pts.push_back({{"name", p.name}, {"dx_mm", p.delta_anat_mm.x()}, {"dy_mm", p.delta_anat_mm.y()},
                       {"dz_mm", p.delta_anat_mm.z()}, {"distance_mm", p.distance_mm}});
      j["points"] = pts;
      j["residual"] = {{"translation_anat_mm", vec_json(r.reading->residual.translation_anat_mm)},
                       {"translation_mm", r.reading->residual.translation_mm},
                       {"rotation_deg", r.reading->residual.rotation_deg}};
      j["latency_ms"] = static_cast<double>(*r.latency_ns) / 1e6;
    }
    if (as_json) {
      print(j);
    } else if (!r.valid()) {
      std::cout << "invalid: " << r.reason << "\n";
    } else {
      char buf[128];
      std::snprintf(buf, sizeof buf, "residual %.2f mm %.2f deg  latency %.1f ms", r.reading->residual.translation_mm,
                    r.reading->residual.rotation_deg, static_cast<double>(*r.latency_ns) / 1e6);
      std::string line = buf;
      for (const auto& p : r.reading->points) {
        std::snprintf(buf, sizeof buf, "  %s %.2f mm", p.name.c_str(), p.distance_mm);
        line += buf;
      }
      std::cout << line << "\n";
    }
    std::cout.flush();
    last_line_ns = now;
    ++lines;
    if (limits.frames && lines >= *limits.frames) done = true;
  };

  while (!done && !g_stop.load()) {
    // Sample by sample: the session takes it, then captures and one line per maxilla sample.
    session.poll(og::nav::host_now_ns(), [&](const og::nav::TrackerSample& s) {
      got_sample = true;
      if (rec) rec->write(s);
      if (done) return;
      report_events();
      if (s.name() != *head_name && s.name() != *maxilla_name) return;
      const std::int64_t now = og::nav::host_now_ns();
      auto_capture(now);
      if (s.name() == *maxilla_name) emit(now);
    });
    report_events();  // holds given up by the poll
    reporter.poll(source, got_sample, "guide");
    if (done) break;
    // The timer: no line for stale_ms (no new maxilla sample) -> evaluate now (a stale pose is invalid).
    if ((got_sample || reporter.connected) && og::nav::host_now_ns() - last_line_ns >= stale_ns) emit(og::nav::host_now_ns());
    if (done) break;
    const LoopStep step = loop_step(source, session.pending_samples(), limits, since_s(t0), got_sample, reporter.connected, connect_limit_s);
    if (step == LoopStep::Stop) break;
    if (step == LoopStep::NothingConnected) {
      const std::string description = source.description(), last_error = source.last_error();
      session.disconnect();
      return report_no_sample_text(description, last_error, "guide", connect_limit_s);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const std::string description = source.description(), last_error = source.last_error();
  session.disconnect();
  if (rec) rec->close();
  if (!got_sample) return report_no_sample_text(description, last_error, "guide", since_s(t0));
  return 0;
}

}  // namespace og::app
