#pragma once
// A tracker source: anything that delivers TrackerSamples from its own I/O thread into a
// single-producer / single-consumer ring (navigation/ring_buffer.h). The NDI Combined API client,
// the OpenIGTLink client and the replay of a recording all implement it, so `orthoguide track`,
// `orthoguide guide` and the Navigate mode treat them alike. One consumer thread pops samples().
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "navigation/ring_buffer.h"
#include "navigation/tracker_sample.h"

namespace og::nav {

/// The ring every source fills (power-of-two capacity; a 400 Hz tracker with 4 tools fills it in
/// 0.64 s if nobody drains it).
using SampleRing = SpscRing<TrackerSample, 1024>;

/// Where a source's session is.
enum class SourceState : std::uint8_t {
  Idle,         ///< not started
  Connecting,   ///< opening / initialising the device or connection
  Tracking,     ///< samples flow
  LostContact,  ///< the device stopped answering or the connection closed; retrying by itself
  Finished,     ///< a finite source (a replay) delivered everything
  Stopped,      ///< stop() was called
};

/// "idle", "connecting", "tracking", "lost contact", "finished", "stopped".
const char* state_name(SourceState state) noexcept;

/// Counters every source keeps (a snapshot; protocol-specific ones are 0 where meaningless).
struct SourceStats {
  std::uint64_t frames = 0;        ///< device frames / messages decoded
  std::uint64_t samples = 0;       ///< TrackerSamples pushed into the ring
  std::uint64_t dropped = 0;       ///< samples dropped because the ring was full
  std::uint64_t crc_errors = 0;    ///< messages with a bad CRC
  std::uint64_t timeouts = 0;      ///< replies that did not (completely) arrive in time
  std::uint64_t other_errors = 0;  ///< malformed messages, device error replies
  std::uint64_t lost_contact = 0;  ///< times the source declared lost contact
  std::uint64_t sessions = 0;      ///< successful connections / initialisations (1 + reconnects)
};

/// The interface. start() spawns the I/O thread and returns at once; stop() joins it (idempotent,
/// also done by the destructor). All accessors are thread-safe.
class TrackerSource {
 public:
  virtual ~TrackerSource() = default;
  /// Starts the I/O thread (no-op when running).
  virtual void start() = 0;
  /// Stops the I/O thread (protocol goodbye best effort) and closes the device.
  virtual void stop() = 0;
  /// The sample ring (consumer side; exactly one thread pops).
  virtual SampleRing& samples() noexcept = 0;
  /// Current state.
  virtual SourceState state() const noexcept = 0;
  /// Counter snapshot.
  virtual SourceStats source_stats() const = 0;
  /// The message of the last error (empty if none), e.g. "/dev/ttyUSB0: no reply within 250 ms".
  virtual std::string last_error() const = 0;
  /// What this source reads, for logs and the UI: "ndi-tcp:192.168.1.10:8765".
  virtual std::string description() const = 0;
};

/// A parsed `--source` argument.
struct SourceSpec {
  enum class Kind : std::uint8_t { NdiSerial, NdiTcp, Igtl, Replay };
  Kind kind = Kind::NdiSerial;
  std::string path;         ///< NdiSerial: device path; Replay: recording file
  std::string host;         ///< NdiTcp / Igtl
  std::uint16_t port = 0;   ///< NdiTcp (default 8765) / Igtl (default 18944)
};

/// Parses "ndi-serial:/dev/ttyUSB0", "ndi-tcp:HOST[:PORT]", "igtl:HOST[:PORT]", "replay:FILE".
/// Throws og::ArgumentError naming the text and the accepted forms on anything else (empty path or
/// host, port not in 1..65535, unknown scheme).
SourceSpec parse_source_spec(const std::string& text);

/// The OpenIGTLink tracking-data resolution asked for by default, ms between messages (about
/// 60 Hz, the frame rate of an NDI Polaris).
inline constexpr int kIgtlDefaultResolutionMs = 16;

/// How open_source configures what it opens.
struct SourceOptions {
  /// NDI: tool names for the port handles in PHSR order; IGTL: device names to accept (empty: all).
  std::vector<std::string> tool_names;
  /// NDI: passive tool definitions to load with PVWR: {name, path to .rom}.
  std::vector<std::pair<std::string, std::string>> rom_files;
  /// Replay: true = as fast as possible, false = at the recorded pace.
  bool replay_max_speed = false;
  /// NDI serial: baud rate requested with COMM.
  int comm_baud = 115200;
  /// OpenIGTLink: ask for QTDATA / TDATA streams (STT_*) at this resolution, ms, on every
  /// connection; 0 = do not ask (take only what the server streams unasked: TRANSFORM / POSITION).
  int igtl_request_tracking_data_ms = kIgtlDefaultResolutionMs;
};

/// Opens (does not start) the source `spec` names. Throws og::ArgumentError on bad options and
/// og::IoError when a replay file cannot be read (devices are opened on the I/O thread, so an
/// absent device shows as LostContact with last_error() naming it).
std::unique_ptr<TrackerSource> open_source(const SourceSpec& spec, const SourceOptions& options);

}  // namespace og::nav
