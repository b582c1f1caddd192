#pragma once
// Recording and replay of tracker samples. The file is JSON lines: a header line
//   {"format":"orthoguide-tracker-recording","version":1,"source":"<device>"}
// then one line per sample
//   {"tool":"probe","T":[16 numbers, row-major T_tracker_tool],"status":"ok","device_frame":12,
//    "device_time_s":0.5,"host_time_ns":123,"rms_mm":0.1}
// Doubles are written in shortest round-trip form (read back bit-exact); non-finite values as the
// strings "nan", "inf", "-inf". Each line goes out in one write() call, so a crash loses at most
// the line being written, and a reader tolerates a truncated last line.
#include <atomic>
#include <cstddef>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "navigation/tracker_sample.h"

namespace og::nav {

/// The "format" value of a recording's header line.
inline constexpr std::string_view kRecordingFormat = "orthoguide-tracker-recording";
/// The format version this program writes and the newest it reads.
inline constexpr int kRecordingVersion = 1;

/// The wire name of a status ("ok", "missing", "out_of_volume", "partially_out_of_volume", "disabled").
std::string_view status_name(ToolStatus status) noexcept;

/// One sample as its recording line (JSON, no trailing newline).
std::string recording_line(const TrackerSample& sample);

/// A new text file written line by line, each line in one write() call (so a crash loses at most
/// the last), fsynced on close: the recording's samples and Navigate mode's event log.
class LineWriter {
 public:
  /// Creates (or truncates) `path`. Throws og::IoError(path, problem) when it cannot.
  explicit LineWriter(const std::string& path);
  /// Closes the file (errors on close are ignored here; call close() to see them).
  ~LineWriter();
  LineWriter(const LineWriter&) = delete;
  LineWriter& operator=(const LineWriter&) = delete;

  /// Writes `line` and a newline. Throws og::IoError on a failed write or after close().
  void write_line(const std::string& line);
  /// fsyncs and closes the file. Idempotent. Throws og::IoError when either fails.
  void close();
  /// The file being written.
  const std::string& path() const noexcept { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
};

/// Appends samples to a new recording file, one flushed line each.
class RecordingWriter {
 public:
  /// Creates (or truncates) `path` and writes the header naming `source` (e.g. "ndi-capi 192.168.1.10").
  /// Throws og::IoError(path, problem) when the file cannot be created or written.
  RecordingWriter(const std::string& path, std::string_view source);
  /// Closes the file (errors on close are ignored here; call close() to see them).
  ~RecordingWriter();
  RecordingWriter(const RecordingWriter&) = delete;
  RecordingWriter& operator=(const RecordingWriter&) = delete;

  /// Writes one sample line in a single write() call. Throws og::IoError on a failed write.
  void write(const TrackerSample& sample);
  /// fsyncs and closes the file; further write() calls throw og::IoError. Idempotent.
  void close();
  /// Samples written so far.
  std::size_t samples_written() const noexcept { return samples_; }
  /// The file being written.
  const std::string& path() const noexcept { return out_.path(); }

 private:
  LineWriter out_;
  std::size_t samples_ = 0;
};

/// A recording read back.
struct Recording {
  /// Format version of the file.
  int version = kRecordingVersion;
  /// The header's "source".
  std::string source;
  /// The samples in file order.
  std::vector<TrackerSample> samples;
  /// True when the last line had no newline and did not parse (a write cut short) and was dropped.
  bool truncated_last_line = false;
};

/// Reads a recording strictly: any malformed line other than an unterminated last one throws
/// og::IoError(path, "line N: <problem>") naming the field (missing, wrong type, out of range,
/// unknown field, unknown status, tool name over 31 bytes, newer version, wrong format).
Recording read_recording(const std::string& path);

/// How fast replay() delivers samples.
enum class ReplayPace {
  /// Back to back, no sleeping.
  AsFastAsPossible,
  /// At recorded speed: sample i is delivered host_time_ns[i] - host_time_ns[0] after the start
  /// (samples whose recorded time goes backwards are delivered at once).
  Recorded,
};

/// Plays `samples` into `sink` in order, unchanged (recorded timestamps kept), at `pace`. Stops
/// early, between samples or within a sleep (checked every <= 20 ms), when `stop` becomes true.
/// Returns the number of samples delivered. Runs on the calling thread.
std::size_t replay(const std::vector<TrackerSample>& samples, ReplayPace pace,
                   const std::function<void(const TrackerSample&)>& sink,
                   const std::atomic<bool>* stop = nullptr);

}  // namespace og::nav
