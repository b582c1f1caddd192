#pragma once
// A simulated NDI Polaris for tests: answers the Combined API on a pseudo-terminal (the client
// opens slave_path()) or on a TCP socket on 127.0.0.1, on its own thread. Tools follow the scripted
// motion of navigation/sim_motion.h plus seeded Gaussian noise; switches inject
// faults (bad CRCs, dropped replies, out-of-volume tools, an unplugged cable). Replies are built
// with the codec's crc16 in exactly the layout navigation/ndi_capi.h parses.
#include <Eigen/Geometry>

#include "navigation/sim_motion.h"

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace og::nav {

/// What the simulator simulates.
struct NdiSimulatorConfig {
  std::vector<SimTool> tools{SimTool{}};  ///< tools, listed by PHSR 02 in this order
  double noise_rms_mm = 0.25;             ///< 3-D RMS of the Gaussian translation noise
  std::uint32_t seed = 1;                 ///< noise seed
  double rms_error_mm = 0.12;             ///< marker RMS reported in every BX record
  /// Passive tools, handed out in this order to PHRQ requests (the reply is SimTool::handle, which
  /// must not clash with `tools`); each needs PVWR data before PINIT. SimTool::name is unused.
  std::vector<SimTool> passive_tools;
  /// 0: the device frame advances by one per BX reply. > 0: frame = 1 + floor(elapsed_s * rate)
  /// since TSTART, like a real camera (BX replies within one frame repeat it).
  double frame_rate_hz = 0.0;
};

/// The fake tracker. The device frame number advances by one per BX reply (first reply: 1), or
/// with the clock when frame_rate_hz > 0.
class NdiSimulator {
 public:
  /// A simulator on a new pseudo-terminal; throws IoError when none can be created.
  static std::unique_ptr<NdiSimulator> open_pty(NdiSimulatorConfig config);
  /// A simulator listening on 127.0.0.1:port (0: the system picks; see tcp_port()).
  static std::unique_ptr<NdiSimulator> listen_tcp(NdiSimulatorConfig config, std::uint16_t port = 0);
  ~NdiSimulator();
  NdiSimulator(const NdiSimulator&) = delete;
  NdiSimulator& operator=(const NdiSimulator&) = delete;

  /// The pty slave path (pty mode; empty for TCP).
  const std::string& slave_path() const { return slave_path_; }
  /// The listening port (TCP mode; 0 for pty).
  std::uint16_t tcp_port() const { return port_; }

  /// Corrupts the CRC of the next n replies.
  void corrupt_next_crcs(int n) { corrupt_.store(n); }
  /// Swallows the next n commands without replying (a stalled device).
  void drop_next_replies(int n) { drop_.store(n); }
  /// Reports `handle` out of the volume (port status bit 0x40, pose still sent) or back in.
  void set_out_of_volume(std::uint8_t handle, bool out);
  /// Reports `handle` missing (handle status 0x02, no pose) or visible again.
  void set_missing(std::uint8_t handle, bool missing);
  /// Sends only the first half of the bytes of the next n replies (a partial reply).
  void truncate_next_replies(int n) { truncate_.store(n); }
  /// Called on the simulator thread right after each BX reply was written, with its device frame
  /// and host_now_ns(). Set before the client starts polling (or pass {} to remove it).
  void set_reply_observer(std::function<void(std::uint32_t frame, std::int64_t host_ns)> observer);
  /// The bytes PVWR wrote to passive `handle`, through the end of the last chunk written, less
  /// trailing zero bytes (the last chunk's padding); empty when none. A RESET clears it.
  std::vector<std::uint8_t> rom_image(std::uint8_t handle) const;
  /// Closes the connection (pty: closes the master, the slave reads EIO; TCP: closes the client
  /// socket and stops listening) until replug().
  void unplug();
  /// TCP: listens on the same port again (IoError if it cannot). pty: ArgumentError (not supported).
  void replug();

  /// Commands received so far (any connection).
  std::uint64_t commands_received() const { return commands_.load(); }
  /// BX replies sent so far.
  std::uint64_t bx_replies() const { return bx_.load(); }
  /// The last device frame number sent in a BX reply.
  std::uint32_t frame_number() const { return frame_.load(); }

 private:
  struct Impl;
  explicit NdiSimulator(NdiSimulatorConfig config);
  void run();

  std::unique_ptr<Impl> impl_;
  std::string slave_path_;
  std::uint16_t port_ = 0;
  std::atomic<int> corrupt_{0}, drop_{0}, truncate_{0};
  std::atomic<std::uint64_t> commands_{0}, bx_{0};
  std::atomic<std::uint32_t> frame_{0};
  std::thread thread_;
};

}  // namespace og::nav
