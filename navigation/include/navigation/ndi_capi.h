#pragma once
// The NDI Combined API (Polaris, Aurora, Vega) as bytes: command formatting with the NDI CRC-16,
// ASCII reply checks (OKAY / ERRORxx / CRC), the PHSR reply and the BX binary tracking reply.
// No device I/O here; a serial or TCP transport sends what format_command() returns and hands
// the reply bytes to the parsers.
//
// Formats follow the public ndicapi sources (PlusToolkit/ndicapi, BSD, Atamai Inc.: ndicapi.cxx
// CalcCRC16, ndiCommandVA, ndiBXHelper, ndiPHSRHelper, ndiErrorString; ndicapi.h bit
// definitions) and NDI's Combined API guide; the code is our own.
#include <Eigen/Geometry>

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/error.h"

namespace og::nav::ndi {

/// CRC-16 of the Combined API: polynomial 0x8005 reflected (0xA001), initial value `crc`
/// (0 for a fresh message), no final xor (= CRC-16/ARC; "INIT:" -> 0xE3A5, "OKAY" -> 0xA896).
std::uint16_t crc16(std::span<const std::uint8_t> bytes, std::uint16_t crc = 0);
/// The same CRC over the bytes of a string.
std::uint16_t crc16(std::string_view text, std::uint16_t crc = 0);

/// "NAME:params" + 4 upper-case hex CRC digits + CR, e.g. ("INIT", "") -> "INIT:E3A5\r".
/// Throws ArgumentError when name is empty or not [A-Z0-9], or params hold a control character.
std::string format_command(std::string_view name, std::string_view params);
/// format_command() of "NAME params" (split at the first space or colon), e.g. "PENA 0AD",
/// "INIT ", "BX 0801"; a trailing CR in `text` is ignored.
std::string format_command_line(std::string_view text);

/// What went wrong with a reply.
enum class ReplyProblem {
  bad_crc,          ///< a CRC in the reply does not match its bytes
  truncated,        ///< fewer bytes than the reply's own lengths say
  bad_start,        ///< a BX reply without the 0xA5C4 start sequence
  malformed,        ///< bytes that do not follow the reply format (unknown handle status, ...)
  device_error,     ///< the device answered "ERRORxx"
  unsupported,      ///< a BX reply option this parser does not decode
};

/// A reply that could not be used. what() reads "NDI reply: <problem>".
class ReplyError : public og::IoError {
 public:
  /// An error of kind `problem`; device_code is the xx of ERRORxx (else 0).
  ReplyError(ReplyProblem problem, const std::string& message, int device_code = 0)
      : og::IoError("NDI reply", message), problem_(problem), device_code_(device_code) {}
  /// The kind of problem.
  ReplyProblem problem() const { return problem_; }
  /// The device error code of an ERRORxx reply, else 0.
  int device_code() const { return device_code_; }

 private:
  ReplyProblem problem_;
  int device_code_;
};

/// The meaning of a device error code (the xx of ERRORxx), "unrecognized error code 0xNN" else.
std::string error_message(int device_code);

/// Checks an ASCII reply "<text><4 hex CRC>[CR]" and returns <text>. Throws ReplyError:
/// truncated (under 4 CRC digits), bad_crc, device_error for "ERRORxx" (message from error_message).
std::string check_ascii_reply(std::string_view reply);
/// check_ascii_reply() and then requires the text to be "OKAY" (malformed otherwise).
void expect_okay(std::string_view reply);

/// Port status bits of PHSR / PHINF / BX (ndicapi.h NDI_TOOL_IN_PORT ... NDI_PARTIALLY_IN_VOLUME).
namespace port_status {
inline constexpr std::uint32_t occupied = 0x01;                ///< a tool is in the port
inline constexpr std::uint32_t switch_1_on = 0x02;             ///< tool switch 1 closed
inline constexpr std::uint32_t switch_2_on = 0x04;             ///< tool switch 2 closed
inline constexpr std::uint32_t switch_3_on = 0x08;             ///< tool switch 3 closed
inline constexpr std::uint32_t initialized = 0x10;             ///< PINIT done
inline constexpr std::uint32_t enabled = 0x20;                 ///< PENA done
inline constexpr std::uint32_t out_of_volume = 0x40;           ///< tool outside the measurement volume (BX/TX)
inline constexpr std::uint32_t partially_out_of_volume = 0x80; ///< some markers outside it (BX/TX)
}  // namespace port_status

/// System status bits of a BX/TX reply (ndicapi.h NDI_COMM_SYNC_ERROR ... NDI_PORT_UNOCCUPIED).
namespace system_status {
inline constexpr std::uint16_t comm_sync_error = 0x0001;         ///< system communication sync error
inline constexpr std::uint16_t too_much_infrared = 0x0002;       ///< too much external infrared
inline constexpr std::uint16_t comm_crc_error = 0x0004;          ///< internal communication CRC error
inline constexpr std::uint16_t comm_recoverable = 0x0008;        ///< recoverable communication error
inline constexpr std::uint16_t hardware_failure = 0x0010;        ///< system hardware failure
inline constexpr std::uint16_t hardware_change = 0x0020;         ///< system hardware changed
inline constexpr std::uint16_t port_occupied = 0x0040;           ///< a port became occupied
inline constexpr std::uint16_t port_unoccupied = 0x0080;         ///< a port became unoccupied
}  // namespace system_status

/// One port handle of a PHSR reply: handle and its 3-hex-digit status (port_status bits).
struct PortHandle {
  std::uint8_t handle = 0;   ///< port handle, 0x01..0xFF
  std::uint32_t status = 0;  ///< port_status bits
};

/// Parses a PHSR reply ("NN" count, then per handle 2 hex handle + 3 hex status); checks CRC and
/// ERRORxx as check_ascii_reply(). Throws ReplyError (malformed / truncated) on bad text.
std::vector<PortHandle> parse_phsr_reply(std::string_view reply);

/// The most .rom bytes a port handle accepts: 1024 (16 PVWR chunks; ndicapi's ndiPVWRFromFile
/// reads at most 1 KiB and writes addresses 0x0000..0x03C0).
inline constexpr std::size_t kMaxRomBytes = 1024;
/// Bytes per PVWR chunk (sent as 128 hex characters).
inline constexpr std::size_t kPvwrChunkBytes = 64;
/// The PHRQ command line asking for a passive (.rom) tool handle: any hardware, any system type,
/// tool type 1 (passive), any port / channel.
inline constexpr std::string_view kPhrqPassiveLine = "PHRQ:*********1****";

/// The PVWR command lines (without CRC, for format_command_line) writing `rom` to `handle`:
/// "PVWR:<handle 2 hex><address 4 hex><128 hex>" per 64 bytes, the last chunk zero-padded.
/// Throws ArgumentError when rom is empty, larger than kMaxRomBytes, or handle is 0.
std::vector<std::string> format_pvwr_lines(std::uint8_t handle, std::span<const std::uint8_t> rom);

/// One decoded PVWR parameter string.
struct PvwrChunk {
  std::uint8_t handle = 0;               ///< port handle
  std::uint16_t address = 0;             ///< byte address in the tool's SROM image
  std::vector<std::uint8_t> bytes;       ///< the 64 data bytes
};
/// Decodes PVWR parameters "<handle 2 hex><address 4 hex><128 hex>" (what the device receives).
/// Throws ReplyError (malformed) on a wrong length or a non-hex character.
PvwrChunk parse_pvwr_params(std::string_view params);

/// Parses a PHRQ reply "<handle 2 hex><CRC>"; checks CRC and ERRORxx as check_ascii_reply().
/// Throws ReplyError (malformed) when the text is not exactly 2 hex digits or the handle is 0.
std::uint8_t parse_phrq_reply(std::string_view reply);

/// BX reply option bits (ndicapi.h).
namespace bx_option {
inline constexpr std::uint16_t transforms = 0x0001;            ///< transformation data (decoded)
inline constexpr std::uint16_t tool_marker_info = 0x0002;      ///< not decoded
inline constexpr std::uint16_t active_single_stray = 0x0004;   ///< not decoded
inline constexpr std::uint16_t marker_positions_3d = 0x0008;   ///< not decoded
inline constexpr std::uint16_t passive_stray = 0x1000;         ///< not decoded
inline constexpr std::uint16_t not_normally_reported = 0x0800; ///< also out-of-volume tools (same layout)
}  // namespace bx_option

/// Handle status byte of a BX record (ndicapi.h NDI_HANDLE_VALID/MISSING/DISABLED).
enum class HandleStatus : std::uint8_t { valid = 0x01, missing = 0x02, disabled = 0x04 };

/// One tool of a BX reply. Pose fields are meaningful only when status == valid.
struct BxToolRecord {
  std::uint8_t handle = 0;                                       ///< port handle
  HandleStatus status = HandleStatus::disabled;                  ///< valid / missing / disabled
  Eigen::Quaterniond q_tracker_tool = Eigen::Quaterniond::Identity();  ///< rotation (q0 qx qy qz as sent)
  Eigen::Vector3d t_tracker_tool_mm = Eigen::Vector3d::Zero();   ///< tool origin in the tracker frame
  double rms_error_mm = 0.0;                                     ///< registration RMS error
  std::uint32_t port_status = 0;                                 ///< port_status bits (0 when disabled)
  std::uint32_t frame_number = 0;                                ///< camera frame (0 when disabled)
  /// T_tracker_tool from the quaternion (normalised) and translation.
  Eigen::Isometry3d T_tracker_tool() const;
};

/// A decoded BX reply.
struct BxReply {
  std::vector<BxToolRecord> tools;   ///< in reply order
  std::uint16_t system_status = 0;   ///< system_status bits
};

/// Decodes a BX reply (options: transforms, optionally | not_normally_reported, e.g. "BX 0801").
/// Layout, little-endian: u16 0xA5C4, u16 body length, u16 header CRC (of the 4 bytes before it),
/// body { u8 handle count; per handle: u8 handle, u8 status; unless disabled: [valid only: 8
/// float32 q0 qx qy qz tx ty tz rms] u32 port status, u32 frame number; then u16 system status },
/// u16 body CRC. A reply starting "ERROR" is checked as ASCII and throws device_error. Throws
/// ReplyError: bad_start, truncated, bad_crc, malformed (unknown handle status, length mismatch,
/// trailing bytes), unsupported (other option bits).
BxReply parse_bx_reply(std::span<const std::uint8_t> reply, std::uint16_t options = bx_option::transforms);

}  // namespace og::nav::ndi
