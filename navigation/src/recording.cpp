// Tracker-sample recordings (JSON lines) and their replay; see navigation/recording.h.
#include "navigation/recording.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <thread>

#include "engine/error.h"
#include "engine/file_io.h"

namespace og::nav {

namespace {

using nlohmann::json;

struct StatusName {
  ToolStatus status;
  std::string_view name;
};
constexpr StatusName kStatusNames[] = {{ToolStatus::Ok, "ok"},
                                       {ToolStatus::Missing, "missing"},
                                       {ToolStatus::OutOfVolume, "out_of_volume"},
                                       {ToolStatus::PartiallyOutOfVolume, "partially_out_of_volume"},
                                       {ToolStatus::Disabled, "disabled"}};

json number_json(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return v;
}

std::string sys_reason() { return std::strerror(errno); }

// A line's problem, turned into IoError(path, "line N: ...") by the reader.
struct LineError {
  std::string problem;
};

double number_field(const json& v, const char* field) {
  if (v.is_number()) return v.get<double>();
  if (v.is_string()) {
    const auto& s = v.get_ref<const std::string&>();
    if (s == "nan") return std::numeric_limits<double>::quiet_NaN();
    if (s == "inf") return std::numeric_limits<double>::infinity();
    if (s == "-inf") return -std::numeric_limits<double>::infinity();
  }
  throw LineError{std::string("field '").append(field).append("' is not a number")};
}

const json& need(const json& j, const char* field) {
  const auto it = j.find(field);
  if (it == j.end()) throw LineError{std::string("missing field '").append(field).append("'")};
  return *it;
}

void check_fields(const json& j, std::initializer_list<const char*> known) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool ok = false;
    for (const char* k : known) ok = ok || it.key() == k;
    if (!ok) throw LineError{std::string("unknown field '").append(it.key()).append("'")};
  }
}

TrackerSample parse_sample(const json& j) {
  if (!j.is_object()) throw LineError{"not a JSON object"};
  check_fields(j, {"tool", "T", "status", "device_frame", "device_time_s", "host_time_ns", "rms_mm"});
  TrackerSample s;
  const json& tool = need(j, "tool");
  if (!tool.is_string()) throw LineError{"field 'tool' is not a string"};
  const auto& name = tool.get_ref<const std::string&>();
  if (name.size() > kToolNameBytes - 1)
    throw LineError{std::string("field 'tool' is longer than ").append(std::to_string(kToolNameBytes - 1)).append(" bytes")};
  if (name.find('\0') != std::string::npos) throw LineError{"field 'tool' contains a NUL"};
  s.set_tool_name(name);
  const json& T = need(j, "T");
  if (!T.is_array() || T.size() != 16) throw LineError{"field 'T' is not an array of 16 numbers"};
  for (std::size_t i = 0; i < 16; ++i) s.T_tracker_tool[i] = number_field(T[i], "T");
  const json& st = need(j, "status");
  if (!st.is_string()) throw LineError{"field 'status' is not a string"};
  bool found = false;
  for (const auto& sn : kStatusNames)
    if (st.get_ref<const std::string&>() == sn.name) s.status = sn.status, found = true;
  if (!found) throw LineError{std::string("field 'status' has unknown value '").append(st.get<std::string>()).append("'")};
  const json& frame = need(j, "device_frame");
  if (!frame.is_number_unsigned()) throw LineError{"field 'device_frame' is not a non-negative integer"};
  s.device_frame = frame.get<std::uint64_t>();
  s.device_time_s = number_field(need(j, "device_time_s"), "device_time_s");
  const json& host = need(j, "host_time_ns");
  if (!host.is_number_integer()) throw LineError{"field 'host_time_ns' is not an integer"};
  if (host.is_number_unsigned() && host.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
    throw LineError{"field 'host_time_ns' is out of range"};
  s.host_time_ns = host.get<std::int64_t>();
  s.marker_rms_mm = number_field(need(j, "rms_mm"), "rms_mm");
  return s;
}

void parse_header(const json& j, Recording& r) {
  if (!j.is_object()) throw LineError{"header is not a JSON object"};
  check_fields(j, {"format", "version", "source"});
  const json& format = need(j, "format");
  if (!format.is_string() || format.get_ref<const std::string&>() != kRecordingFormat)
    throw LineError{std::string("field 'format' is not '").append(kRecordingFormat).append("'")};
  const json& version = need(j, "version");
  if (!version.is_number_integer() || version.get<std::int64_t>() < 1) throw LineError{"field 'version' is not a positive integer"};
  if (version.get<std::int64_t>() > kRecordingVersion)
    throw LineError{std::string("field 'version' is ")
                        .append(std::to_string(version.get<std::int64_t>()))
                        .append(", newer than this program reads (")
                        .append(std::to_string(kRecordingVersion))
                        .append(")")};
  r.version = version.get<int>();
  const json& source = need(j, "source");
  if (!source.is_string()) throw LineError{"field 'source' is not a string"};
  r.source = source.get<std::string>();
}

}  // namespace

std::string_view status_name(ToolStatus status) noexcept {
  for (const auto& sn : kStatusNames)
    if (sn.status == status) return sn.name;
  return "unknown";
}

std::string recording_line(const TrackerSample& sample) {
  json T = json::array();
  for (double v : sample.T_tracker_tool) T.push_back(number_json(v));
  json j = json::object();
  j["tool"] = std::string(sample.name());
  j["T"] = std::move(T);
  j["status"] = std::string(status_name(sample.status));
  j["device_frame"] = sample.device_frame;
  j["device_time_s"] = number_json(sample.device_time_s);
  j["host_time_ns"] = sample.host_time_ns;
  j["rms_mm"] = number_json(sample.marker_rms_mm);
  // Invalid UTF-8 in a tool name is replaced (U+FFFD) rather than failing the recording.
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}

LineWriter::LineWriter(const std::string& path) : path_(path) {
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) throw IoError(path, std::string("cannot create (").append(sys_reason()).append(")"));
}

LineWriter::~LineWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void LineWriter::write_line(const std::string& line_no_newline) {
  if (fd_ < 0) throw IoError(path_, "write after close");
  const std::string line = std::string(line_no_newline).append("\n");
  std::size_t done = 0;
  while (done < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + done, line.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw IoError(path_, std::string("write failed (").append(sys_reason()).append(")"));
    }
    done += static_cast<std::size_t>(n);
  }
}

void LineWriter::close() {
  if (fd_ < 0) return;
  const int fd = fd_;
  fd_ = -1;
  const bool synced = ::fsync(fd) == 0;
  const std::string reason = synced ? "" : sys_reason();
  if (::close(fd) != 0 && synced) throw IoError(path_, std::string("close failed (").append(sys_reason()).append(")"));
  if (!synced) throw IoError(path_, std::string("fsync failed (").append(reason).append(")"));
}

RecordingWriter::RecordingWriter(const std::string& path, std::string_view source) : out_(path) {
  json h = json::object();
  h["format"] = std::string(kRecordingFormat);
  h["version"] = kRecordingVersion;
  h["source"] = std::string(source);
  out_.write_line(h.dump(-1, ' ', false, json::error_handler_t::replace));
}

RecordingWriter::~RecordingWriter() = default;

void RecordingWriter::write(const TrackerSample& sample) {
  out_.write_line(recording_line(sample));
  ++samples_;
}

void RecordingWriter::close() { out_.close(); }

Recording read_recording(const std::string& path) {
  const std::string text = read_whole_file(path);
  Recording r;
  std::size_t pos = 0, line_no = 0;
  bool header_seen = false;
  while (pos < text.size()) {
    ++line_no;
    const std::size_t nl = text.find('\n', pos);
    const bool terminated = nl != std::string::npos;
    const std::string_view line(text.data() + pos, (terminated ? nl : text.size()) - pos);
    pos = terminated ? nl + 1 : text.size();
    try {
      json j;
      try {
        j = json::parse(line);
      } catch (const json::parse_error&) {
        if (!terminated && header_seen) {  // a write cut short by a crash
          r.truncated_last_line = true;
          break;
        }
        throw LineError{line.empty() ? std::string("empty line") : std::string("not valid JSON")};
      }
      if (!header_seen) {
        parse_header(j, r);
        header_seen = true;
      } else {
        r.samples.push_back(parse_sample(j));
      }
    } catch (const LineError& e) {
      throw IoError(path, std::string("line ").append(std::to_string(line_no)).append(": ").append(e.problem));
    } catch (const json::exception& e) {
      throw IoError(path, std::string("line ").append(std::to_string(line_no)).append(": ").append(e.what()));
    }
  }
  if (!header_seen) throw IoError(path, "empty file (no header line)");
  return r;
}

std::size_t replay(const std::vector<TrackerSample>& samples, ReplayPace pace,
                   const std::function<void(const TrackerSample&)>& sink, const std::atomic<bool>* stop) {
  using Clock = std::chrono::steady_clock;
  const auto stopped = [stop] { return stop != nullptr && stop->load(std::memory_order_relaxed); };
  const auto start = Clock::now();
  std::size_t delivered = 0;
  for (const TrackerSample& s : samples) {
    if (stopped()) break;
    if (pace == ReplayPace::Recorded) {
      const auto due = start + std::chrono::nanoseconds(s.host_time_ns - samples.front().host_time_ns);
      for (auto now = Clock::now(); now < due; now = Clock::now()) {
        if (stopped()) return delivered;
        std::this_thread::sleep_until(std::min(due, now + std::chrono::milliseconds(20)));
      }
    }
    sink(s);
    ++delivered;
  }
  return delivered;
}

}  // namespace og::nav
