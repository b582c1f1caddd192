#pragma once
// An OpenIGTLink client (through libOpenIGTLink, Debian's libopenigtlink-dev): connects to a
// server (PLUS Server, 3D Slicer, the reference example servers, `orthoguide tracker-sim`) and
// turns TRANSFORM, POSITION, QTDATA and TDATA messages (header versions 1 and 2) into
// TrackerSamples on its own thread. On every connection it first asks for tracking data,
// STT_QTDATA and STT_TDATA (servers such as the reference TrackingDataServer stream only when
// asked; a server that does not know them ignores them), and sends STP_* on stop. Device frames,
// counted from 1, tie the tools of one instant together: one per QTDATA / TDATA message (all tools
// of one tracker frame) and one per distinct header timestamp (TRANSFORMs of one frame stamped
// alike, as PLUS sends them); an unstamped TRANSFORM / POSITION gives frame 0, "no known instant".
// A closed connection -> lost contact, then reconnect.
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "navigation/tracker_source.h"

namespace og::nav {

/// What an IgtlClient session does.
struct IgtlClientConfig {
  std::string host = "127.0.0.1";
  std::uint16_t port = 18944;
  /// Device names to accept (TRANSFORM/POSITION: the message's device name; QTDATA/TDATA: the
  /// element's name); empty = every name. Others are counted in `ignored`.
  std::vector<std::string> accept_names;
  /// Ask for tracking-data streams on connect: STT_QTDATA and STT_TDATA with this resolution
  /// (ms between messages); 0 = do not ask.
  int request_tracking_data_ms = kIgtlDefaultResolutionMs;
  /// Connect timeout and pause between reconnection attempts, ms.
  int connect_timeout_ms = 1000;
  int retry_delay_ms = 100;
  /// Messages larger than this (bytes of body) are skipped as malformed.
  std::uint64_t max_body_bytes = 1u << 20;
};

/// Counters specific to OpenIGTLink (beside SourceStats).
struct IgtlClientStats {
  std::uint64_t transform = 0, position = 0, qtdata = 0, tdata = 0;  ///< messages of each type
  std::uint64_t ignored = 0;      ///< other types, or names not accepted
  std::uint64_t version2 = 0;     ///< messages with a version-2 header
};

/// The client.
class IgtlClient final : public TrackerSource {
 public:
  explicit IgtlClient(IgtlClientConfig config);
  ~IgtlClient() override;
  IgtlClient(const IgtlClient&) = delete;
  IgtlClient& operator=(const IgtlClient&) = delete;

  void start() override;
  void stop() override;
  SampleRing& samples() noexcept override { return ring_; }
  SourceState state() const noexcept override { return state_.load(); }
  SourceStats source_stats() const override;
  std::string last_error() const override;
  std::string description() const override;
  IgtlClientStats igtl_stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  IgtlClientConfig config_;
  SampleRing ring_;
  std::atomic<SourceState> state_{SourceState::Idle};
};

}  // namespace og::nav
