#include "navigation/scenario.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "engine/error.h"
#include "engine/transform_json.h"
#include "engine/file_io.h"

namespace og::nav {

namespace {

using nlohmann::json;

// Strict field access; every problem names the source, the JSON path and what was expected.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& path, const std::string& problem) const {
    throw og::ArgumentError(std::string(source_).append(": ").append(path).append(": ").append(problem));
  }
  void only_keys(const json& obj, const std::string& path, const std::set<std::string>& allowed) const {
    for (auto it = obj.begin(); it != obj.end(); ++it)
      if (!allowed.count(it.key()))
        fail(path.empty() ? it.key() : std::string(path).append(".").append(it.key()), "unknown key");
  }
  const json* find(const json& obj, const std::string& key) const {
    const auto it = obj.find(key);
    return it == obj.end() ? nullptr : &*it;
  }
  const json& need(const json& obj, const std::string& path, const std::string& key) const {
    const json* v = find(obj, key);
    if (!v) fail(join(path, key), "missing (required)");
    return *v;
  }
  static std::string join(const std::string& path, const std::string& key) {
    return path.empty() ? key : std::string(path).append(".").append(key);
  }
  double number(const json& v, const std::string& path, double lo, double hi, bool lo_open = false) const {
    if (!v.is_number()) fail(path, "expected a number");
    const double d = v.get<double>();
    if (!std::isfinite(d) || d < lo || d > hi || (lo_open && d == lo)) {
      std::string range = std::string(lo_open ? "(" : "[").append(fmt(lo)).append(", ").append(fmt(hi)).append("]");
      fail(path, std::string("expected a number in ").append(range).append(", got ").append(v.dump()));
    }
    return d;
  }
  std::int64_t integer(const json& v, const std::string& path, std::int64_t lo, std::int64_t hi) const {
    if (!v.is_number_integer())
      fail(path, std::string("expected an integer, got ").append(v.dump()));
    const bool neg = v.is_number_integer() && !v.is_number_unsigned() && v.get<std::int64_t>() < 0;
    if (!neg && v.is_number_unsigned() && v.get<std::uint64_t>() > static_cast<std::uint64_t>(hi))
      fail(path, std::string("expected an integer in [").append(std::to_string(lo)).append(", ")
                     .append(std::to_string(hi)).append("], got ").append(v.dump()));
    const std::int64_t i = v.get<std::int64_t>();
    if (i < lo || i > hi)
      fail(path, std::string("expected an integer in [").append(std::to_string(lo)).append(", ")
                     .append(std::to_string(hi)).append("], got ").append(v.dump()));
    return i;
  }
  std::string string(const json& v, const std::string& path) const {
    if (!v.is_string()) fail(path, std::string("expected a string, got ").append(v.dump()));
    return v.get<std::string>();
  }
  bool boolean(const json& v, const std::string& path) const {
    if (!v.is_boolean()) fail(path, std::string("expected true or false, got ").append(v.dump()));
    return v.get<bool>();
  }
  Eigen::VectorXd vector(const json& v, const std::string& path, int n, const char* what) const {
    const std::string expected = std::string("expected ").append(what);
    if (!v.is_array() || static_cast<int>(v.size()) != n) fail(path, expected);
    Eigen::VectorXd out(n);
    for (int i = 0; i < n; ++i) {
      const json& e = v[static_cast<std::size_t>(i)];
      if (!e.is_number() || !std::isfinite(e.get<double>())) fail(path, expected);
      out[i] = e.get<double>();
    }
    return out;
  }
  Eigen::Vector3d direction(const json& v, const std::string& path) const {
    const Eigen::Vector3d d = vector(v, path, 3, "an array of 3 numbers");
    if (d.norm() < 1e-12) fail(path, "expected a non-zero direction");
    return d;
  }
  static std::string fmt(double d) {
    if (d == std::numeric_limits<double>::max()) return "inf";
    std::ostringstream o;
    o << d;
    return o.str();
  }

 private:
  std::string source_;
};

SimTool parse_tool(const Reader& r, const json& t, const std::string& path) {
  if (!t.is_object()) r.fail(path, "expected an object");
  r.only_keys(t, path,
              {"name", "handle", "center_mm", "amplitude_mm", "axis", "period_frames", "q_tracker_tool",
               "rotation_amplitude_deg", "rotation_axis", "move", "T_tracker_target", "move_start_frame",
               "move_frames", "tour"});
  SimTool tool;
  const double big = std::numeric_limits<double>::max();
  tool.name = r.string(r.need(t, path, "name"), Reader::join(path, "name"));
  if (tool.name.empty() || tool.name.size() > 31)
    r.fail(Reader::join(path, "name"), "expected a name of 1 to 31 bytes");
  if (const json* v = r.find(t, "handle")) tool.handle = static_cast<std::uint8_t>(r.integer(*v, Reader::join(path, "handle"), 1, 255));
  if (const json* v = r.find(t, "center_mm")) tool.center_mm = r.vector(*v, Reader::join(path, "center_mm"), 3, "an array of 3 numbers");
  if (const json* v = r.find(t, "amplitude_mm")) tool.amplitude_mm = r.number(*v, Reader::join(path, "amplitude_mm"), -big, big);
  if (const json* v = r.find(t, "axis")) tool.axis = r.direction(*v, Reader::join(path, "axis"));
  if (const json* v = r.find(t, "period_frames")) tool.period_frames = r.number(*v, Reader::join(path, "period_frames"), 0, big, true);
  if (const json* v = r.find(t, "q_tracker_tool")) {
    const std::string p = Reader::join(path, "q_tracker_tool");
    const Eigen::VectorXd q = r.vector(*v, p, 4, "an array of 4 numbers [w, x, y, z]");
    if (std::abs(q.norm() - 1.0) > 1e-6) r.fail(p, "expected a unit quaternion [w, x, y, z] (|q| = 1 within 1e-6)");
    tool.q_tracker_tool = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
  }
  if (const json* v = r.find(t, "rotation_amplitude_deg"))
    tool.rotation_amplitude_deg = r.number(*v, Reader::join(path, "rotation_amplitude_deg"), -360, 360);
  if (const json* v = r.find(t, "rotation_axis")) tool.rotation_axis = r.direction(*v, Reader::join(path, "rotation_axis"));
  if (const json* v = r.find(t, "move")) tool.move = r.boolean(*v, Reader::join(path, "move"));
  if (const json* v = r.find(t, "T_tracker_target")) {
    const std::string p = Reader::join(path, "T_tracker_target");
    try {
      tool.T_tracker_target = rigid_from_json(*v);
    } catch (const TransformJsonError& e) {
      r.fail(std::string(p).append(e.where()), e.problem());
    }
  }
  if (const json* v = r.find(t, "move_start_frame"))
    tool.move_start_frame = static_cast<std::uint64_t>(r.integer(*v, Reader::join(path, "move_start_frame"), 0, std::numeric_limits<std::int64_t>::max()));
  if (const json* v = r.find(t, "move_frames"))
    tool.move_frames = static_cast<std::uint64_t>(r.integer(*v, Reader::join(path, "move_frames"), 1, std::numeric_limits<std::int64_t>::max()));
  if (const json* v = r.find(t, "tour")) {
    const std::string p = Reader::join(path, "tour");
    if (!v->is_object()) r.fail(p, "expected an object");
    r.only_keys(*v, p, {"stops_mm", "start_frame", "travel_frames", "rest_frames", "loop"});
    const std::string sp = Reader::join(p, "stops_mm");
    const json& stops = r.need(*v, p, "stops_mm");
    if (!stops.is_array() || stops.empty()) r.fail(sp, "expected a non-empty array of [x, y, z] stops");
    for (std::size_t i = 0; i < stops.size(); ++i)
      tool.tour.stops_mm.push_back(r.vector(stops[i], sp + "[" + std::to_string(i) + "]", 3, "an array of 3 numbers"));
    const std::int64_t most = std::numeric_limits<std::int32_t>::max();
    if (const json* f = r.find(*v, "start_frame"))
      tool.tour.start_frame = static_cast<std::uint64_t>(r.integer(*f, Reader::join(p, "start_frame"), 0, most));
    if (const json* f = r.find(*v, "travel_frames"))
      tool.tour.travel_frames = static_cast<std::uint64_t>(r.integer(*f, Reader::join(p, "travel_frames"), 1, most));
    if (const json* f = r.find(*v, "rest_frames"))
      tool.tour.rest_frames = static_cast<std::uint64_t>(r.integer(*f, Reader::join(p, "rest_frames"), 1, most));
    if (const json* f = r.find(*v, "loop")) tool.tour.loop = r.boolean(*f, Reader::join(p, "loop"));
  }
  return tool;
}

ScenarioEvent parse_event(const Reader& r, const json& e, const std::string& path, const std::vector<SimTool>& tools) {
  if (!e.is_object()) r.fail(path, "expected an object");
  ScenarioEvent ev;
  const std::string name = r.string(r.need(e, path, "event"), Reader::join(path, "event"));
  ev.at_s = r.number(r.need(e, path, "at_s"), Reader::join(path, "at_s"), 0, 1e6);
  std::set<std::string> keys{"at_s", "event"};
  if (name == "corrupt_crc") {
    ev.kind = ScenarioEvent::Kind::CorruptCrc;
    keys.insert("count");
    if (const json* v = r.find(e, "count")) ev.count = static_cast<int>(r.integer(*v, Reader::join(path, "count"), 1, 1000000));
  } else if (name == "stall") {
    ev.kind = ScenarioEvent::Kind::Stall;
    keys.insert("ms");
    ev.ms = static_cast<int>(r.integer(r.need(e, path, "ms"), Reader::join(path, "ms"), 1, 3600000));
  } else if (name == "disconnect") {
    ev.kind = ScenarioEvent::Kind::Disconnect;
    keys.insert("for_s");
    ev.for_s = r.number(r.need(e, path, "for_s"), Reader::join(path, "for_s"), 0, 3600, true);
  } else if (name == "out_of_volume" || name == "missing") {
    ev.kind = name == "missing" ? ScenarioEvent::Kind::Missing : ScenarioEvent::Kind::OutOfVolume;
    keys.insert("tool");
    keys.insert("for_s");
    ev.tool = r.string(r.need(e, path, "tool"), Reader::join(path, "tool"));
    if (std::none_of(tools.begin(), tools.end(), [&](const SimTool& t) { return t.name == ev.tool; }))
      r.fail(Reader::join(path, "tool"), std::string("expected the name of one of the scenario's tools, got \"").append(ev.tool).append("\""));
    ev.for_s = r.number(r.need(e, path, "for_s"), Reader::join(path, "for_s"), 0, 3600, true);
  } else {
    r.fail(Reader::join(path, "event"), std::string("expected \"corrupt_crc\", \"stall\", \"disconnect\", \"out_of_volume\" or \"missing\", got \"")
                                            .append(name).append("\""));
  }
  r.only_keys(e, path, keys);
  return ev;
}

}  // namespace

const char* event_name(ScenarioEvent::Kind kind) noexcept {
  switch (kind) {
    case ScenarioEvent::Kind::CorruptCrc: return "corrupt_crc";
    case ScenarioEvent::Kind::Stall: return "stall";
    case ScenarioEvent::Kind::Disconnect: return "disconnect";
    case ScenarioEvent::Kind::OutOfVolume: return "out_of_volume";
    case ScenarioEvent::Kind::Missing: return "missing";
  }
  return "unknown";
}

Scenario parse_scenario(std::string_view text, const std::string& source_name) {
  const Reader r(source_name);
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {  // also out_of_range.406: a number beyond double
    throw og::ArgumentError(std::string(source_name).append(": not JSON (").append(e.what()).append(")"));
  }
  if (!j.is_object()) r.fail("(top level)", "expected an object");
  r.only_keys(j, "", {"format", "version", "protocol", "frame_rate_hz", "noise_rms_mm", "seed", "igtl_message",
                      "igtl_header_version", "tools", "events"});
  const std::string format = r.string(r.need(j, "", "format"), "format");
  if (format != kScenarioFormat) r.fail("format", std::string("expected \"").append(kScenarioFormat).append("\", got \"").append(format).append("\""));
  r.integer(r.need(j, "", "version"), "version", kScenarioVersion, kScenarioVersion);
  Scenario s;
  const std::string protocol = r.string(r.need(j, "", "protocol"), "protocol");
  if (protocol == "ndi") s.protocol = Scenario::Protocol::Ndi;
  else if (protocol == "igtl") s.protocol = Scenario::Protocol::Igtl;
  else r.fail("protocol", std::string("expected \"ndi\" or \"igtl\", got \"").append(protocol).append("\""));
  if (const json* v = r.find(j, "frame_rate_hz")) s.frame_rate_hz = r.number(*v, "frame_rate_hz", 0, 10000, true);
  if (const json* v = r.find(j, "noise_rms_mm")) s.noise_rms_mm = r.number(*v, "noise_rms_mm", 0, 100);
  if (const json* v = r.find(j, "seed")) s.seed = static_cast<std::uint32_t>(r.integer(*v, "seed", 0, 4294967295LL));
  if (const json* v = r.find(j, "igtl_message")) {
    const std::string m = r.string(*v, "igtl_message");
    if (m == "transform") s.igtl_message = IgtlServerConfig::Message::Transform;
    else if (m == "position") s.igtl_message = IgtlServerConfig::Message::Position;
    else if (m == "qtdata") s.igtl_message = IgtlServerConfig::Message::QtData;
    else if (m == "tdata") s.igtl_message = IgtlServerConfig::Message::TData;
    else r.fail("igtl_message", std::string("expected \"transform\", \"position\", \"qtdata\" or \"tdata\", got \"").append(m).append("\""));
  }
  if (const json* v = r.find(j, "igtl_header_version")) s.igtl_header_version = static_cast<int>(r.integer(*v, "igtl_header_version", 1, 2));
  const json& tools = r.need(j, "", "tools");
  if (!tools.is_array() || tools.empty()) r.fail("tools", "expected a non-empty array of tool objects");
  std::set<std::string> names;
  std::set<int> handles;
  for (std::size_t i = 0; i < tools.size(); ++i) {
    const std::string path = std::string("tools[").append(std::to_string(i)).append("]");
    SimTool t = parse_tool(r, tools[i], path);
    if (!names.insert(t.name).second) r.fail(path + ".name", std::string("expected a unique name, \"").append(t.name).append("\" is used twice"));
    if (!handles.insert(t.handle).second) r.fail(path + ".handle", std::string("expected a unique handle, ").append(std::to_string(t.handle)).append(" is used twice"));
    s.tools.push_back(std::move(t));
  }
  if (const json* v = r.find(j, "events")) {
    if (!v->is_array()) r.fail("events", "expected an array of event objects");
    for (std::size_t i = 0; i < v->size(); ++i)
      s.events.push_back(parse_event(r, (*v)[i], std::string("events[").append(std::to_string(i)).append("]"), s.tools));
  }
  return s;
}

Scenario read_scenario(const std::string& path) { return parse_scenario(og::read_whole_file(path), path); }

// ---- the runner ---------------------------------------------------------------------------------

ScenarioRunner::ScenarioRunner(Scenario scenario, ScenarioTransport transport, std::uint16_t port)
    : scenario_(std::move(scenario)), transport_(transport) {
  const bool ndi = transport_ != ScenarioTransport::Igtl;
  if (ndi != (scenario_.protocol == Scenario::Protocol::Ndi))
    throw og::ArgumentError(std::string("scenario protocol \"").append(ndi ? "igtl" : "ndi")
                                .append(ndi ? "\" needs an OpenIGTLink server (--igtl PORT)" : "\" needs an NDI simulator (--ndi-pty or --ndi-tcp PORT)"));
  for (std::size_t i = 0; i < scenario_.events.size(); ++i) {
    const ScenarioEvent& e = scenario_.events[i];
    const std::string where = std::string("events[").append(std::to_string(i)).append("] (").append(event_name(e.kind)).append("): ");
    if (!ndi && (e.kind == ScenarioEvent::Kind::CorruptCrc || e.kind == ScenarioEvent::Kind::OutOfVolume))
      throw og::ArgumentError(std::string(where).append("not expressible over OpenIGTLink (NDI only)"));
    if (transport_ == ScenarioTransport::NdiPty && e.kind == ScenarioEvent::Kind::Disconnect)
      throw og::ArgumentError(std::string(where).append("a pseudo-terminal cannot be replugged; use --ndi-tcp PORT"));
    actions_.push_back({e.at_s, i, false});
    if (e.kind == ScenarioEvent::Kind::Disconnect || e.kind == ScenarioEvent::Kind::OutOfVolume ||
        e.kind == ScenarioEvent::Kind::Missing)
      actions_.push_back({e.at_s + e.for_s, i, true});
  }
  std::stable_sort(actions_.begin(), actions_.end(), [](const Action& a, const Action& b) { return a.at_s < b.at_s; });
  if (ndi) {
    NdiSimulatorConfig c;
    c.tools = scenario_.tools;
    c.noise_rms_mm = scenario_.noise_rms_mm;
    c.seed = scenario_.seed;
    c.frame_rate_hz = scenario_.frame_rate_hz;
    ndi_ = transport_ == ScenarioTransport::NdiPty ? NdiSimulator::open_pty(c) : NdiSimulator::listen_tcp(c, port);
  } else {
    IgtlServerConfig c;
    c.tools = scenario_.tools;
    c.message = scenario_.igtl_message;
    c.header_version = scenario_.igtl_header_version;
    c.frame_rate_hz = scenario_.frame_rate_hz;
    c.noise_rms_mm = scenario_.noise_rms_mm;
    c.seed = scenario_.seed;
    igtl_ = IgtlServer::listen(c, port);
  }
}

ScenarioRunner::~ScenarioRunner() { stop(); }

void ScenarioRunner::start() {
  if (thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = false;
  }
  thread_ = std::thread([this] { run(); });
}

void ScenarioRunner::stop() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

std::uint16_t ScenarioRunner::port() const { return ndi_ ? ndi_->tcp_port() : igtl_->port(); }

std::string ScenarioRunner::where() const {
  if (transport_ == ScenarioTransport::NdiPty) return ndi_->slave_path();
  return std::string("127.0.0.1:").append(std::to_string(port()));
}

std::string ScenarioRunner::source_spec() const {
  switch (transport_) {
    case ScenarioTransport::NdiPty: return "ndi-serial:" + where();
    case ScenarioTransport::NdiTcp: return "ndi-tcp:" + where();
    case ScenarioTransport::Igtl: return "igtl:" + where();
  }
  return "";
}

void ScenarioRunner::run() {
  const auto t0 = std::chrono::steady_clock::now();
  for (const Action& a : actions_) {
    const auto due = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(a.at_s));
    std::unique_lock<std::mutex> lock(mutex_);
    if (cv_.wait_until(lock, due, [this] { return stop_; })) return;
    lock.unlock();
    perform(a);
    actions_done_.fetch_add(1);
  }
}

void ScenarioRunner::perform(const Action& a) {
  const ScenarioEvent& e = scenario_.events[a.event];
  const auto handle_of = [this](const std::string& name) {
    for (const SimTool& t : scenario_.tools)
      if (t.name == name) return t.handle;
    return std::uint8_t{0};
  };
  switch (e.kind) {
    case ScenarioEvent::Kind::CorruptCrc:
      if (ndi_) ndi_->corrupt_next_crcs(e.count);
      break;
    case ScenarioEvent::Kind::Stall:
      // NDI: each swallowed command costs the client one reply timeout (250 ms by default).
      if (ndi_) ndi_->drop_next_replies(std::max(1, (e.ms + 249) / 250));
      else igtl_->stall_for_ms(e.ms);
      break;
    case ScenarioEvent::Kind::Disconnect:
      if (ndi_) {
        if (a.end) ndi_->replug();
        else ndi_->unplug();
      } else if (!a.end) {
        // The server keeps listening; silence for for_s stands for the cable being out.
        igtl_->stall_for_ms(static_cast<int>(std::lround(e.for_s * 1000)));
        igtl_->disconnect_client();
      }
      break;
    case ScenarioEvent::Kind::OutOfVolume:
      if (ndi_) ndi_->set_out_of_volume(handle_of(e.tool), !a.end);
      break;
    case ScenarioEvent::Kind::Missing:
      if (ndi_) ndi_->set_missing(handle_of(e.tool), !a.end);
      else igtl_->set_missing(e.tool, !a.end);
      break;
  }
}

}  // namespace og::nav
