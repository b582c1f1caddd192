#pragma once
// A TrackerSource that plays a recording (navigation/recording.h) back on its own thread into
// the sample ring, at the recorded pace or as fast as possible, then reports Finished.
//
// Timestamps: host_time_ns is re-stamped with host_now_ns() at delivery (so staleness checks and
// latencies downstream mean what they mean live); device_frame, device_time_s, the pose, status
// and marker RMS are delivered exactly as recorded (bit-exact). The recorded host times are kept
// in recording() for whoever needs them; they also set the pace.
#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "navigation/recording.h"
#include "navigation/tracker_source.h"

namespace og::nav {

/// How a ReplaySource plays.
struct ReplayOptions {
  /// AsFastAsPossible never drops: it waits for ring space. Recorded drops when the ring is full.
  ReplayPace pace = ReplayPace::Recorded;
  /// Tool names to deliver (empty: every tool); samples of other tools are skipped.
  std::vector<std::string> tool_names;
  /// Re-stamp host_time_ns at delivery (default); false keeps the recorded host times.
  bool restamp_host_time = true;
};

/// Replays one recording file.
class ReplaySource final : public TrackerSource {
 public:
  /// Reads `path` now (read_recording: throws og::IoError naming the file and line).
  ReplaySource(const std::string& path, ReplayOptions options);
  ~ReplaySource() override;
  ReplaySource(const ReplaySource&) = delete;
  ReplaySource& operator=(const ReplaySource&) = delete;

  void start() override;
  void stop() override;
  SampleRing& samples() noexcept override { return ring_; }
  SourceState state() const noexcept override { return state_.load(); }
  SourceStats source_stats() const override;
  std::string last_error() const override;
  /// "replay:<path>".
  std::string description() const override { return "replay:" + path_; }
  /// The recording as read (recorded timestamps).
  const Recording& recording() const noexcept { return recording_; }

 private:
  void run();
  std::string path_;
  ReplayOptions options_;
  Recording recording_;
  std::vector<TrackerSample> selected_;
  SampleRing ring_;
  std::atomic<SourceState> state_{SourceState::Idle};
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> samples_{0}, dropped_{0};
  std::thread thread_;
};

}  // namespace og::nav
