#pragma once
// One pose of one tracked tool as a tracker reports it: a plain, trivially copyable value, so it
// can travel through og::nav::SpscRing by memcpy and be written to a log as raw bytes.
#include <Eigen/Geometry>

#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <string_view>
#include <type_traits>

namespace og::nav {

/// Tracking state of a tool in one frame (the NDI/Atracsys vocabulary).
enum class ToolStatus : std::uint8_t { Ok, Missing, OutOfVolume, PartiallyOutOfVolume, Disabled };

/// Bytes of TrackerSample::tool_name, including the terminating NUL (names are truncated to 31).
inline constexpr std::size_t kToolNameBytes = 32;

/// One tool's pose in one tracker frame.
struct TrackerSample {
  /// Tool name, NUL-terminated and NUL-padded (set through set_tool_name()).
  std::array<char, kToolNameBytes> tool_name{};
  /// T_tracker_tool, row-major 4x4 (tool-frame points, mm, into the tracker frame); identity by
  /// default. Plain doubles because Eigen::Matrix4d is not trivially copyable.
  std::array<double, 16> T_tracker_tool{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  /// Frame counter of the tracking device.
  std::uint64_t device_frame = 0;
  /// Device timestamp, seconds (device clock, arbitrary epoch).
  double device_time_s = 0.0;
  /// Host monotonic timestamp (std::chrono::steady_clock), nanoseconds, taken on reception.
  std::int64_t host_time_ns = 0;
  /// Tracking state; the pose is meaningful only for Ok and PartiallyOutOfVolume.
  ToolStatus status = ToolStatus::Missing;
  /// RMS marker fit error reported by the device, mm.
  double marker_rms_mm = 0.0;

  /// Sets tool_name from `name`, truncated to kToolNameBytes - 1 bytes, rest NUL-filled.
  void set_tool_name(std::string_view name) noexcept {
    tool_name.fill('\0');
    const std::size_t n = name.size() < kToolNameBytes - 1 ? name.size() : kToolNameBytes - 1;
    for (std::size_t i = 0; i < n; ++i) tool_name[i] = name[i];
  }
  /// The tool name up to its first NUL.
  std::string_view name() const noexcept {
    std::size_t n = 0;
    while (n < kToolNameBytes && tool_name[n] != '\0') ++n;
    return {tool_name.data(), n};
  }
  /// T_tracker_tool as an Eigen matrix.
  Eigen::Matrix4d T_tracker_tool_matrix() const noexcept {
    Eigen::Matrix4d m;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) m(r, c) = T_tracker_tool[static_cast<std::size_t>(4 * r + c)];
    return m;
  }
  /// Stores `T` (a 4x4 rigid transform, tool frame into tracker frame) row-major.
  void set_T_tracker_tool(const Eigen::Matrix4d& T) noexcept {
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) T_tracker_tool[static_cast<std::size_t>(4 * r + c)] = T(r, c);
  }
};

static_assert(std::is_trivially_copyable_v<TrackerSample>, "TrackerSample must travel by memcpy");
static_assert(std::is_standard_layout_v<TrackerSample>, "TrackerSample must have a C layout");

/// The host monotonic clock (steady_clock) in nanoseconds, the clock of TrackerSample::host_time_ns.
inline std::int64_t host_now_ns() noexcept {
  return static_cast<std::int64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count());
}

}  // namespace og::nav
