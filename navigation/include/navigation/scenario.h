#pragma once
// Tracker scenarios: a JSON file that scripts a simulated tracker (its protocol, tools, noise and
// timed faults) and a ScenarioRunner that plays it on an NdiSimulator (pty or TCP) or an
// IgtlServer. `orthoguide tracker-sim` runs one; the tests run them in-process.
//
// File (every key checked; unknown keys are errors):
//   {"format": "orthoguide-tracker-scenario", "version": 1, "protocol": "ndi" | "igtl",
//    "frame_rate_hz": 60, "noise_rms_mm": 0.25, "seed": 1,
//    "igtl_message": "transform" | "position" | "qtdata" | "tdata", "igtl_header_version": 1 | 2,
//    "tools": [{"name", "handle", "center_mm": [3], "amplitude_mm", "axis": [3], "period_frames",
//               "q_tracker_tool": [w, x, y, z], "rotation_amplitude_deg", "rotation_axis": [3],
//               "move", "T_tracker_target": [[4] x 4 rows], "move_start_frame", "move_frames",
//               "tour": {"stops_mm": [[3], ...], "start_frame", "travel_frames", "rest_frames", "loop"}}],
//    "events": [{"at_s": 2.0, "event": "corrupt_crc", "count": 3}, {"at_s", "event": "stall", "ms"},
//               {"at_s", "event": "disconnect", "for_s"}, {"at_s", "event": "out_of_volume", "tool", "for_s"},
//               {"at_s", "event": "missing", "tool", "for_s"}]}
// Required: format, version, protocol, tools (each with a name). Other keys default as in SimTool
// and below.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "navigation/igtl_server.h"
#include "navigation/ndi_simulator.h"
#include "navigation/sim_motion.h"

namespace og::nav {

/// The "format" value of a scenario file.
inline constexpr std::string_view kScenarioFormat = "orthoguide-tracker-scenario";
/// The scenario version this code reads.
inline constexpr int kScenarioVersion = 1;

/// One timed fault.
struct ScenarioEvent {
  enum class Kind : std::uint8_t { CorruptCrc, Stall, Disconnect, OutOfVolume, Missing };
  Kind kind = Kind::Stall;
  double at_s = 0;    ///< seconds after the runner starts (>= 0)
  int count = 1;      ///< CorruptCrc: replies to corrupt (>= 1)
  int ms = 0;         ///< Stall: milliseconds (>= 1)
  double for_s = 0;   ///< Disconnect / OutOfVolume / Missing: duration, s (> 0)
  std::string tool;   ///< OutOfVolume / Missing: the tool's name
};

/// "corrupt_crc", "stall", "disconnect", "out_of_volume", "missing".
const char* event_name(ScenarioEvent::Kind kind) noexcept;

/// A parsed scenario.
struct Scenario {
  enum class Protocol : std::uint8_t { Ndi, Igtl };
  Protocol protocol = Protocol::Ndi;
  double frame_rate_hz = 60.0;   ///< IGTL: messages per second; NDI: BX frames are polled by the client
  double noise_rms_mm = 0.25;    ///< 3-D RMS translation noise
  std::uint32_t seed = 1;        ///< noise seed
  IgtlServerConfig::Message igtl_message = IgtlServerConfig::Message::Transform;
  int igtl_header_version = 1;   ///< 1 or 2
  std::vector<SimTool> tools;    ///< at least one; unique names (and unique NDI handles)
  std::vector<ScenarioEvent> events;  ///< in file order
};

/// Parses scenario JSON strictly. Throws og::ArgumentError("<source_name>: <json path>: <problem>"),
/// e.g. "s.json: tools[1].center_mm: expected an array of 3 numbers".
Scenario parse_scenario(std::string_view text, const std::string& source_name);
/// Reads and parses a scenario file (og::IoError when it cannot be read).
Scenario read_scenario(const std::string& path);

/// Where a ScenarioRunner serves.
enum class ScenarioTransport : std::uint8_t { NdiPty, NdiTcp, Igtl };

/// Owns the simulator a scenario needs and fires its events at their times on its own thread.
class ScenarioRunner {
 public:
  /// Creates the simulator (listening at once; port 0: the system picks). Throws og::ArgumentError
  /// when the transport does not fit the protocol or an event cannot be expressed on it (NDI-only
  /// faults over IGTL, disconnect on a pty, a tool the scenario lacks), og::IoError when it cannot listen.
  ScenarioRunner(Scenario scenario, ScenarioTransport transport, std::uint16_t port = 0);
  ~ScenarioRunner();
  ScenarioRunner(const ScenarioRunner&) = delete;
  ScenarioRunner& operator=(const ScenarioRunner&) = delete;

  /// Starts the event clock and thread (no-op when running).
  void start();
  /// Stops the event thread (the simulator keeps serving until destruction).
  void stop();
  /// Where it listens: the pty slave path, or "127.0.0.1:PORT".
  std::string where() const;
  /// A --source spec that reaches it: "ndi-serial:/dev/pts/N", "ndi-tcp:127.0.0.1:P", "igtl:127.0.0.1:P".
  std::string source_spec() const;
  /// The TCP port (0 for a pty).
  std::uint16_t port() const;
  /// Event actions (starts and ends) performed so far.
  std::uint64_t actions_done() const { return actions_done_.load(); }
  /// The scenario being played.
  const Scenario& scenario() const { return scenario_; }
  /// The simulators (exactly one is non-null).
  NdiSimulator* ndi() { return ndi_.get(); }
  IgtlServer* igtl() { return igtl_.get(); }

 private:
  struct Action {
    double at_s;
    std::size_t event;
    bool end;  ///< the end of a timed event
  };
  void run();
  void perform(const Action& a);

  Scenario scenario_;
  ScenarioTransport transport_;
  std::unique_ptr<NdiSimulator> ndi_;
  std::unique_ptr<IgtlServer> igtl_;
  std::vector<Action> actions_;
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  bool stop_ = false;
  std::atomic<std::uint64_t> actions_done_{0};
};

}  // namespace og::nav
