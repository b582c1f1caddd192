#pragma once
// One OpenIGTLink message (58-byte header + body) decoded into tool poses, with no socket: what
// IgtlClient does with each message it reads, as a pure function (tested and fuzzed on its own).
#include <Eigen/Core>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace og::nav {

/// What became of one message.
enum class IgtlOutcome : std::uint8_t {
  Poses,        ///< TRANSFORM / POSITION / QTDATA / TDATA decoded into `poses`
  Ignored,      ///< a well-formed message of another type
  BadVersion,   ///< header version not 1 or 2 (framing lost)
  BadSize,      ///< header body size differs from the body given
  BadCrc,       ///< CRC-64 of the body differs from the header's
  BadExtended,  ///< version-2 extended header inconsistent with the body size
  Malformed,    ///< content size wrong for its type
};

/// A decoded message.
struct IgtlDecoded {
  IgtlOutcome outcome = IgtlOutcome::Malformed;  ///< see IgtlOutcome
  std::string type, device;                      ///< header fields (NUL-trimmed)
  double time_s = 0.0;                           ///< header timestamp, seconds
  bool version2 = false;                         ///< content came from a version-2 body
  std::string error;                             ///< one line when outcome is not Poses / Ignored
  /// (tool name, T_tracker_tool) per pose, in message order (quaternions normalised).
  std::vector<std::pair<std::string, Eigen::Matrix4d>> poses;
};

/// Decodes `header` (exactly 58 bytes, else BadSize) and its `body`. Never throws on any bytes.
IgtlDecoded decode_igtl_message(std::span<const std::uint8_t> header, std::span<const std::uint8_t> body);

}  // namespace og::nav
