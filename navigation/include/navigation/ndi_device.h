#pragma once
// An NDI Combined API session (Polaris, Vega) over a byte stream: serial (termios) or TCP.
// The client initialises the device (reset, INIT, COMM, PHSR/PINIT/PENA, TSTART), then tracks
// on its own thread with BX 0801, pushing one TrackerSample per handle and new device frame
// (a repeated frame number of a handle is not pushed again) into an SpscRing. Passive tools are
// loaded from .rom files (PHRQ + PVWR) at every initialisation. Reply
// errors are counted; a few in a row (or a closed stream) -> "lost contact", then reconnect.
// Bytes are built and parsed by navigation/ndi_capi.h.
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "engine/error.h"
#include "navigation/ring_buffer.h"
#include "navigation/tracker_sample.h"
#include "navigation/tracker_source.h"

namespace og::nav {

/// No reply bytes arrived within the timeout. what() reads "<device>: <problem>".
class TimeoutError : public og::IoError {
 public:
  using og::IoError::IoError;
};

/// A bidirectional byte stream to a tracker. Every call returns or throws within its timeout.
class ByteStream {
 public:
  virtual ~ByteStream() = default;
  /// Writes all bytes; throws TimeoutError / IoError (naming the device) on failure.
  virtual void write_all(std::span<const std::uint8_t> bytes, int timeout_ms) = 0;
  /// Reads 1..out.size() bytes, waiting up to timeout_ms; returns 0 on timeout. Throws IoError
  /// when the peer closed the stream or on a read error.
  virtual std::size_t read_some(std::span<std::uint8_t> out, int timeout_ms) = 0;
  /// Serial break (tcsendbreak); no-op on streams without one.
  virtual void send_break() {}
  /// Changes the host baud rate; no-op on streams without one. Throws ArgumentError on an
  /// unsupported rate.
  virtual void set_baud(int /*baud*/) {}
  /// True for a serial line (the client then sends a break and COMM).
  virtual bool is_serial() const { return false; }
  /// The device name used in error messages (path or host:port).
  virtual const std::string& name() const = 0;
};

/// A serial port (or pseudo-terminal slave) in raw 8N1 mode, opened non-blocking.
class SerialPort final : public ByteStream {
 public:
  /// Opens `path` at `baud`; throws IoError(path, ...) when it cannot.
  explicit SerialPort(std::string path, int baud = 9600);
  ~SerialPort() override;
  SerialPort(const SerialPort&) = delete;
  SerialPort& operator=(const SerialPort&) = delete;
  void write_all(std::span<const std::uint8_t> bytes, int timeout_ms) override;
  std::size_t read_some(std::span<std::uint8_t> out, int timeout_ms) override;
  void send_break() override;
  void set_baud(int baud) override;
  bool is_serial() const override { return true; }
  const std::string& name() const override { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
};

/// A TCP connection (TCP_NODELAY) to host:port.
class TcpStream final : public ByteStream {
 public:
  /// Connects to host:port within timeout_ms; throws IoError("host:port", ...) when it cannot.
  TcpStream(const std::string& host, std::uint16_t port, int timeout_ms = 1000);
  ~TcpStream() override;
  TcpStream(const TcpStream&) = delete;
  TcpStream& operator=(const TcpStream&) = delete;
  void write_all(std::span<const std::uint8_t> bytes, int timeout_ms) override;
  std::size_t read_some(std::span<std::uint8_t> out, int timeout_ms) override;
  const std::string& name() const override { return name_; }

 private:
  std::string name_;
  int fd_ = -1;
};

/// Reads one ASCII reply up to and including CR (at most 4096 bytes); throws TimeoutError when
/// the whole reply does not arrive within timeout_ms, IoError on a closed stream / overlong reply.
std::string read_ascii_reply(ByteStream& stream, int timeout_ms);
/// Reads one BX reply: the binary form (6-byte header, then its body length + 2 CRC bytes) or an
/// ASCII "ERRORxx" reply up to CR. Header CRC is not checked here (parse_bx_reply does).
std::vector<std::uint8_t> read_bx_reply(ByteStream& stream, int timeout_ms);

/// What an NdiClient session does.
struct NdiClientConfig {
  /// Tool names for the port handles in the order PHSR 02 lists them; "port_XX" beyond.
  std::vector<std::string> tool_names;
  /// Baud rate requested with COMM on serial streams (9600 ... 921600); 0 = keep 9600.
  int comm_baud = 115200;
  /// Timeout of one reply, ms.
  int reply_timeout_ms = 250;
  /// Wait for the RESET reply after a serial break, ms; without one, "RESET 0" is sent.
  int break_reply_timeout_ms = 100;
  /// Reply errors (CRC, timeout, partial) in a row that mean "lost contact".
  int max_consecutive_errors = 3;
  /// Pause between reconnection attempts, ms.
  int retry_delay_ms = 50;
  /// Pause between BX polls, ms (0: poll as fast as the device answers new frames; after a reply
  /// that repeats the last frame, wait a quarter of the nominal frame period).
  int poll_interval_ms = 0;
  /// Passive tools: {tool name, .rom path}, loaded at every initialisation (PHRQ, PVWR, PINIT,
  /// PENA D) before the wired handles; the handle's samples carry the tool name.
  std::vector<std::pair<std::string, std::string>> rom_files;
  /// The device's nominal frame rate: device_time_s = frame / this (Polaris 60, Vega 60-400 Hz).
  double nominal_frame_rate_hz = 60.0;
  /// When the ring lacks room for one reply's samples, wait up to this long for the consumer
  /// before the next BX poll, then poll anyway and count the drops. 0 (the default, and the rule
  /// for a live camera): never wait - the producer does not block, it drops and counts. Only
  /// time-compressed simulations (a simulator answering far faster than any camera) set it.
  int full_ring_wait_ms = 0;
};

/// Where the session is (Idle, Connecting, Tracking, LostContact, Stopped).
using NdiState = SourceState;

/// Counters of a session (frames = BX replies decoded, samples = samples pushed: a repeated
/// frame of a handle is decoded but not pushed).
using NdiClientStats = SourceStats;

/// The Combined API client. start() spawns the session thread; stop() sends TSTOP and joins.
class NdiClient final : public TrackerSource {
 public:
  /// Ring of samples to the consumer thread.
  using Ring = SampleRing;
  /// Opens a fresh stream (called for the first session and every reconnect); may throw IoError.
  using Opener = std::function<std::unique_ptr<ByteStream>()>;

  /// A client that opens its streams with `opener`.
  /// `description` names the device in logs and the UI ("ndi-serial:/dev/ttyUSB0").
  NdiClient(Opener opener, NdiClientConfig config, std::string description = "ndi");
  ~NdiClient() override;
  NdiClient(const NdiClient&) = delete;
  NdiClient& operator=(const NdiClient&) = delete;

  /// Starts the session thread (no-op when running).
  void start() override;
  /// Sends TSTOP (best effort), stops the thread and closes the stream.
  void stop() override;
  /// The sample ring (consumer side: one thread pops).
  Ring& samples() noexcept override { return ring_; }
  /// Current state.
  NdiState state() const noexcept override { return state_.load(); }
  /// Counter snapshot.
  NdiClientStats stats() const;
  SourceStats source_stats() const override { return stats(); }
  /// The message of the last error (empty if none).
  std::string last_error() const override;
  std::string description() const override { return description_; }

 private:
  void run();
  void initialise(ByteStream& s);
  void load_passive_tool(ByteStream& s, const std::string& tool, const std::string& rom_path);
  bool track_once(ByteStream& s);  // true when the reply held a frame not seen before
  std::string raw_command(ByteStream& s, const std::string& line);
  std::string command(ByteStream& s, const std::string& line);
  void note_error(const std::string& what);

  Opener opener_;
  NdiClientConfig config_;
  std::string description_;
  Ring ring_;
  std::vector<std::string> handle_names_;
  std::vector<std::uint8_t> handles_;
  std::vector<std::uint32_t> last_frames_;  // per handles_ entry: the last frame pushed (0: none)
  std::atomic<NdiState> state_{NdiState::Idle};
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::atomic<std::uint64_t> frames_{0}, samples_{0}, crc_errors_{0}, timeouts_{0}, other_errors_{0},
      lost_contact_{0}, sessions_{0};
  mutable std::mutex error_mutex_;
  std::string last_error_;
};

}  // namespace og::nav
