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
#include "navigation/chain_files.h"
#include "navigation/recording.h"
#include "navigation/scenario.h"
#include "navigation/tracker_source.h"
#include "navigation/transform_chain.h"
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

json matrix_json(const Eigen::Matrix4d& m) {
  json rows = json::array();
  for (int r = 0; r < 4; ++r) {
    json row = json::array();
    for (int c = 0; c < 4; ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

/// Reports state changes of `src` on stderr (with its last error).
struct StateReporter {
  og::nav::SourceState last = og::nav::SourceState::Idle;
  bool connected = false;
  void poll(const og::nav::TrackerSource& src, const char* cmd) {
    const og::nav::SourceState s = src.state();
    if (s == og::nav::SourceState::Tracking) connected = true;
    if (s == last) return;
    last = s;
    std::string line = std::string("orthoguide ").append(cmd).append(": ").append(src.description()).append(": ")
                           .append(og::nav::state_name(s));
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
LoopStep loop_step(og::nav::TrackerSource& src, const RunLimits& limits, double t_s, bool got_sample, bool connected,
                   double connect_limit_s) {
  if (limits.seconds && t_s >= *limits.seconds) return LoopStep::Stop;
  if (src.state() == og::nav::SourceState::Finished && src.samples().size_approx() == 0) return LoopStep::Stop;
  if (!got_sample && !connected && t_s >= connect_limit_s) return LoopStep::NothingConnected;
  return LoopStep::Continue;
}

/// "orthoguide CMD: SOURCE: no sample arrived within S s (last error)" on stderr; returns exit code 1.
int report_no_sample(og::nav::TrackerSource& src, const char* cmd, double waited_s) {
  const std::string err = src.last_error();
  std::cerr << "orthoguide " << cmd << ": " << src.description() << ": " << kConnectWait << " within " << waited_s << " s"
            << (err.empty() ? "" : " (" + err + ")") << "\n";
  return 1;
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
                                {"source", "frames", "seconds", "record"});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional.front() + "'");
  const og::nav::SourceSpec spec = source_arg(a);
  const RunLimits limits = run_limits(a);
  og::nav::SourceOptions options;
  add_tools(ta.tools, options);
  options.replay_max_speed = a.flag("fast");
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
        j["T_tracker_tool"] = matrix_json(s.T_tracker_tool_matrix());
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
    reporter.poll(*src, "track");
    if (done) break;
    const LoopStep step = loop_step(*src, limits, since_s(t0), got_sample, reporter.connected, connect_limit_s);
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

bool usable(const og::nav::TrackerSample& s) {
  return s.status == og::nav::ToolStatus::Ok || s.status == og::nav::ToolStatus::PartiallyOutOfVolume;
}

Eigen::Isometry3d iso(const og::nav::TrackerSample& s) {
  Eigen::Isometry3d T;
  T.matrix() = s.T_tracker_tool_matrix();
  return T;
}

/// Head and maxilla from the same instant: the same device frame, else (no frame numbers)
/// host times within 20 ms.
bool same_instant(const og::nav::TrackerSample& a, const og::nav::TrackerSample& b) {
  if (a.device_frame != 0 && b.device_frame != 0) return a.device_frame == b.device_frame;
  return std::llabs(a.host_time_ns - b.host_time_ns) <= 20'000'000;
}

json vec_json(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

}  // namespace

int cmd_guide(int argc, char** argv) {
  ToolArgs ta = split_tool_args(argc, argv);
  const auto a = og::cli::parse(static_cast<int>(ta.rest.size()), ta.rest.data(), 2, {"json", "fast"},
                                {"plan", "registration", "source", "head", "maxilla", "segment", "calibration",
                                 "init-after-s", "save-calibration", "stale-ms", "frames", "seconds"});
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
  std::optional<double> init_after_s;
  if (a.value("init-after-s")) init_after_s = *a.number("init-after-s", 0, 1e6);
  const auto cal_path = a.value("calibration");
  const auto reg_path = a.value("registration");
  if (cal_path && init_after_s) throw UsageError("--calibration and --init-after-s are exclusive");
  if (cal_path && a.value("save-calibration")) throw UsageError("--save-calibration needs a calibration captured from the stream, not --calibration");
  if (!cal_path && !reg_path) throw UsageError("--registration REG.json is required (unless --calibration CAL.json is given)");
  const bool as_json = a.flag("json");

  const og::plan::NavigationPlan plan = og::plan::read_navigation_plan(*plan_path);
  std::string segment;
  if (const auto s = a.value("segment")) {
    if (!plan.find_segment(*s)) {
      std::string names;
      for (const auto& seg : plan.segments) names.append(names.empty() ? "" : ", ").append(seg.name);
      throw UsageError("--segment '" + *s + "': the plan has no such segment (it has: " + names + ")");
    }
    segment = *s;
  } else if (plan.find_segment("maxilla")) {
    segment = "maxilla";
  } else if (plan.segments.size() == 1) {
    segment = plan.segments.front().name;
  } else {
    throw UsageError("--segment NAME is required: the plan has " + std::to_string(plan.segments.size()) +
                     " segments and none is named 'maxilla'");
  }
  std::optional<og::nav::ChainCalibration> calibration;
  og::nav::RegistrationResult reg;
  if (cal_path) calibration = og::nav::read_chain_calibration(*cal_path);
  else reg = og::nav::read_registration_result(*reg_path);

  og::nav::SourceOptions options;
  add_tools(ta.tools, options);
  if (options.tool_names.empty()) options.tool_names = {*head_name, *maxilla_name};
  options.replay_max_speed = a.flag("fast");
  std::unique_ptr<og::nav::TrackerSource> src = og::nav::open_source(spec, options);

  og::nav::ChainOptions chain_options;
  chain_options.max_age_ns = static_cast<std::int64_t>(stale_ms * 1e6);
  std::optional<og::nav::TransformChain> chain;
  if (calibration) chain.emplace(*calibration, plan, segment, chain_options);

  install_stop_signals();
  const double connect_limit_s = limits.seconds ? *limits.seconds : 10.0;
  src->start();
  const auto t0 = std::chrono::steady_clock::now();
  StateReporter reporter;
  FrameDedupe dedupe;
  std::optional<og::nav::TrackerSample> head, maxilla;
  // Registration-time samples (first frame with both markers valid).
  std::optional<og::nav::TrackerSample> head_reg, max_reg;
  std::int64_t reg_time_ns = 0;
  std::uint64_t lines = 0;
  std::int64_t last_line_ns = og::nav::host_now_ns();
  bool got_sample = false, done = false;
  const std::int64_t stale_ns = chain_options.max_age_ns;

  const auto try_calibrate = [&]() {
    if (chain || !head || !maxilla || !usable(*head) || !usable(*maxilla) || !same_instant(*head, *maxilla)) return;
    if (!head_reg) {
      head_reg = head;
      max_reg = maxilla;
      reg_time_ns = std::max(head->host_time_ns, maxilla->host_time_ns);
    }
    if (init_after_s && static_cast<double>(std::max(head->host_time_ns, maxilla->host_time_ns) - reg_time_ns) <
                            *init_after_s * 1e9)
      return;
    og::nav::ChainCalibration c;
    if (reg.T_ct_tracker) {
      c = og::nav::calibrate_chain(*reg.T_ct_tracker, iso(*max_reg), iso(*head_reg), iso(*head), iso(*maxilla));
    } else {
      c.T_ct_maxR = *reg.T_ct_maxR;
      c.T_maxR_head = og::nav::relative_pose(iso(*max_reg), iso(*head_reg));
      c.T_head_maxPi = og::nav::relative_pose(iso(*head), iso(*maxilla));
    }
    calibration = c;
    chain.emplace(c, plan, segment, chain_options);
    if (const auto save = a.value("save-calibration")) og::nav::write_chain_calibration(*save, c);
    std::cerr << "orthoguide guide: calibrated (" << (init_after_s ? "splint exchange after " + std::to_string(*init_after_s) + " s" : "one frame") << ")\n";
  };

  const auto emit = [&]() {
    const std::int64_t now = og::nav::host_now_ns();
    json j;
    j["host_time_ns"] = now;
    if (!chain) {
      j["valid"] = false;
      j["reason"] = head_reg && init_after_s ? "calibrating: waiting for the intermediate splint (--init-after-s)"
                                             : "calibrating: waiting for both markers valid in the same frame";
    } else {
      std::optional<og::nav::PoseSample> h, m;
      if (head) h = og::nav::pose_sample(*head);
      if (maxilla) m = og::nav::pose_sample(*maxilla);
      const og::nav::ChainResult r = chain->evaluate(h, m, now);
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
        j["latency_ms"] = static_cast<double>(now - maxilla->host_time_ns) / 1e6;
      }
    }
    if (as_json) {
      std::cout << j.dump() << "\n";
    } else if (!j["valid"].get<bool>()) {
      std::cout << "invalid: " << j["reason"].get<std::string>() << "\n";
    } else {
      char buf[128];
      std::snprintf(buf, sizeof buf, "residual %.2f mm %.2f deg  latency %.1f ms", j["residual"]["translation_mm"].get<double>(),
                    j["residual"]["rotation_deg"].get<double>(), j["latency_ms"].get<double>());
      std::string line = buf;
      for (const auto& p : j["points"]) {
        std::snprintf(buf, sizeof buf, "  %s %.2f mm", p["name"].get<std::string>().c_str(), p["distance_mm"].get<double>());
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
    og::nav::TrackerSample s;
    while (!done && src->samples().try_pop(s)) {
      got_sample = true;
      if (dedupe.repeated(s)) continue;
      if (s.name() == *head_name) {
        head = s;
        try_calibrate();
      } else if (s.name() == *maxilla_name) {
        maxilla = s;
        try_calibrate();
        emit();
      }
    }
    reporter.poll(*src, "guide");
    if (done) break;
    // The timer: no line for stale_ms (no new maxilla sample) -> evaluate now (a stale pose is invalid).
    if ((got_sample || reporter.connected) && og::nav::host_now_ns() - last_line_ns >= stale_ns) emit();
    if (done) break;
    const LoopStep step = loop_step(*src, limits, since_s(t0), got_sample, reporter.connected, connect_limit_s);
    if (step == LoopStep::Stop) break;
    if (step == LoopStep::NothingConnected) {
      src->stop();
      return report_no_sample(*src, "guide", connect_limit_s);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  src->stop();
  if (!got_sample) return report_no_sample(*src, "guide", since_s(t0));
  return 0;
}

}  // namespace og::app
