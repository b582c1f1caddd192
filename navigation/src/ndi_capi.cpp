// NDI Combined API codec. Formats after the public ndicapi sources (PlusToolkit/ndicapi, BSD:
// ndicapi.cxx CalcCRC16 / ndiCommandVA / ndiBXHelper / ndiPHSRHelper / ndiErrorString, ndicapi.h)
// and NDI's Combined API guide; our own implementation.
#include "navigation/ndi_capi.h"

#include <array>
#include <bit>
#include <cstdio>

namespace og::nav::ndi {
namespace {

// CRC-16/ARC table: reflected polynomial 0xA001, built at compile time.
constexpr std::array<std::uint16_t, 256> make_crc_table() {
  std::array<std::uint16_t, 256> table{};
  for (unsigned i = 0; i < 256; ++i) {
    unsigned c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1U) != 0 ? (c >> 1) ^ 0xA001U : c >> 1;
    table[i] = static_cast<std::uint16_t>(c);
  }
  return table;
}
constexpr std::array<std::uint16_t, 256> kCrcTable = make_crc_table();

std::string hex(unsigned value, int digits) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%0*X", digits, value);
  return buf;
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

// Parses exactly `digits` hex characters at text[pos]; -1 when any is not hex.
long parse_hex(std::string_view text, std::size_t pos, std::size_t digits) {
  long value = 0;
  for (std::size_t i = 0; i < digits; ++i) {
    const int d = hex_digit(text[pos + i]);
    if (d < 0) return -1;
    value = value * 16 + d;
  }
  return value;
}

// Little-endian reader over the BX bytes that throws `truncated` past the end.
class Reader {
 public:
  explicit Reader(std::span<const std::uint8_t> bytes) : bytes_(bytes) {}
  std::size_t left() const { return bytes_.size() - pos_; }
  std::uint8_t u8(const char* what) {
    need(1, what);
    return bytes_[pos_++];
  }
  std::uint16_t u16(const char* what) {
    need(2, what);
    const auto v = static_cast<std::uint16_t>(bytes_[pos_] | (bytes_[pos_ + 1] << 8));
    pos_ += 2;
    return v;
  }
  std::uint32_t u32(const char* what) {
    need(4, what);
    std::uint32_t v = 0;
    for (int i = 3; i >= 0; --i) v = (v << 8) | bytes_[pos_ + static_cast<std::size_t>(i)];
    pos_ += 4;
    return v;
  }
  double f32(const char* what) { return static_cast<double>(std::bit_cast<float>(u32(what))); }

 private:
  void need(std::size_t n, const char* what) const {
    if (left() < n)
      throw ReplyError(ReplyProblem::malformed,
                       std::string("BX body ends inside ").append(what).append(" (body length disagrees with its records)"));
  }
  std::span<const std::uint8_t> bytes_;
  std::size_t pos_ = 0;
};

}  // namespace

std::uint16_t crc16(std::span<const std::uint8_t> bytes, std::uint16_t crc) {
  for (const std::uint8_t b : bytes) crc = static_cast<std::uint16_t>((crc >> 8) ^ kCrcTable[(crc ^ b) & 0xFFU]);
  return crc;
}

std::uint16_t crc16(std::string_view text, std::uint16_t crc) {
  return crc16(std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()), crc);
}

std::string format_command(std::string_view name, std::string_view params) {
  if (name.empty()) throw og::ArgumentError("NDI command: empty command name");
  for (const char c : name)
    if (!((c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9')))
      throw og::ArgumentError(std::string("NDI command: name '").append(name).append("' is not upper-case letters and digits"));
  for (const char c : params)
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7E)
      throw og::ArgumentError(std::string("NDI command ").append(name).append(": parameters hold a non-printable character"));
  std::string out(name);
  out.append(":").append(params);
  out.append(hex(crc16(out), 4)).append("\r");
  return out;
}

std::string format_command_line(std::string_view text) {
  if (!text.empty() && text.back() == '\r') text.remove_suffix(1);
  const std::size_t split = text.find_first_of(" :");
  if (split == std::string_view::npos) return format_command(text, {});
  return format_command(text.substr(0, split), text.substr(split + 1));
}

std::string error_message(int code) {
  switch (code) {
    case 0x01: return "invalid command";
    case 0x02: return "command too long";
    case 0x03: return "command too short";
    case 0x04: return "invalid CRC calculated for command";
    case 0x05: return "time-out on command execution";
    case 0x06: return "unable to set up new communication parameters";
    case 0x07: return "incorrect number of command parameters";
    case 0x08: return "invalid port handle selected";
    case 0x09: return "invalid tracking priority selected (must be S, D or B)";
    case 0x0A: return "invalid LED selected";
    case 0x0B: return "invalid LED state selected (must be B, F or S)";
    case 0x0C: return "command is invalid while in the current mode";
    case 0x0D: return "no tool assigned to the selected port handle";
    case 0x0E: return "selected port handle not initialized";
    case 0x0F: return "selected port handle not enabled";
    case 0x10: return "system not initialized";
    case 0x11: return "unable to stop tracking";
    case 0x12: return "unable to start tracking";
    case 0x13: return "unable to initialize tool-in-port";
    case 0x14: return "invalid position sensor or field generator characterization parameters";
    case 0x15: return "unable to initialize the measurement system";
    case 0x16: return "unable to start diagnostic mode";
    case 0x17: return "unable to stop diagnostic mode";
    case 0x18: return "unable to determine environmental infrared or magnetic interference";
    case 0x19: return "unable to read firmware version information";
    case 0x1A: return "internal measurement system error";
    case 0x1B: return "unable to initialize for environmental infrared diagnostics";
    case 0x1C: return "unable to set marker firing signature";
    case 0x1D: return "unable to search for SROM IDs";
    case 0x1E: return "unable to read SROM data";
    case 0x1F: return "unable to write SROM data";
    case 0x20: return "unable to select SROM";
    case 0x21: return "unable to perform tool current test";
    case 0x22: return "no camera parameters for the wavelength of a tool enabled for tracking";
    case 0x23: return "command parameter out of range";
    case 0x24: return "unable to select parameters by volume";
    case 0x25: return "unable to determine the supported features list";
    case 0x29: return "SCU hardware changed state (a card was removed or added)";
    case 0x2A: return "main processor firmware corrupt";
    case 0x2B: return "no memory available for dynamic allocation (heap full)";
    case 0x2C: return "requested port handle has not been allocated";
    case 0x2D: return "requested port handle has become unoccupied";
    case 0x2E: return "all port handles have been allocated";
    case 0x2F: return "invalid port description";
    case 0x30: return "requested port already assigned to a port handle";
    case 0x31: return "invalid input or output state";
    case 0xF1: return "too much environmental infrared";
    case 0xF4: return "unable to erase flash EPROM";
    case 0xF5: return "unable to write flash EPROM";
    case 0xF6: return "unable to read flash EPROM";
    default: return std::string("unrecognized error code 0x").append(hex(static_cast<unsigned>(code) & 0xFFFFU, 2));
  }
}

std::string check_ascii_reply(std::string_view reply) {
  if (!reply.empty() && reply.back() == '\r') reply.remove_suffix(1);
  if (reply.size() < 4)
    throw ReplyError(ReplyProblem::truncated,
                     std::string("ASCII reply of ").append(std::to_string(reply.size())).append(" characters has no 4-digit CRC"));
  const std::string_view text = reply.substr(0, reply.size() - 4);
  const long sent = parse_hex(reply, reply.size() - 4, 4);
  if (sent < 0) throw ReplyError(ReplyProblem::bad_crc, std::string("ASCII reply CRC '").append(reply.substr(text.size())).append("' is not hex"));
  const std::uint16_t computed = crc16(text);
  if (static_cast<std::uint16_t>(sent) != computed)
    throw ReplyError(ReplyProblem::bad_crc, std::string("CRC mismatch: reply says ")
                                                .append(hex(static_cast<unsigned>(sent), 4))
                                                .append(", its text gives ")
                                                .append(hex(computed, 4)));
  if (text.starts_with("ERROR")) {
    const long code = text.size() >= 7 ? parse_hex(text, 5, 2) : -1;
    if (code < 0) throw ReplyError(ReplyProblem::malformed, std::string("unreadable error reply '").append(text).append("'"));
    throw ReplyError(ReplyProblem::device_error,
                     std::string("device error 0x").append(hex(static_cast<unsigned>(code), 2)).append(": ").append(error_message(static_cast<int>(code))),
                     static_cast<int>(code));
  }
  return std::string(text);
}

void expect_okay(std::string_view reply) {
  const std::string text = check_ascii_reply(reply);
  if (text != "OKAY") throw ReplyError(ReplyProblem::malformed, std::string("expected OKAY, got '").append(text).append("'"));
}

std::vector<PortHandle> parse_phsr_reply(std::string_view reply) {
  const std::string text = check_ascii_reply(reply);
  if (text.size() < 2) throw ReplyError(ReplyProblem::truncated, "PHSR reply shorter than its 2-digit handle count");
  const long count = parse_hex(text, 0, 2);
  if (count < 0) throw ReplyError(ReplyProblem::malformed, "PHSR handle count is not hex");
  const std::size_t expected = 2 + 5 * static_cast<std::size_t>(count);
  if (text.size() < expected)
    throw ReplyError(ReplyProblem::truncated, std::string("PHSR reply announces ")
                                                  .append(std::to_string(count))
                                                  .append(" handles but holds ")
                                                  .append(std::to_string(text.size()))
                                                  .append(" of the ")
                                                  .append(std::to_string(expected))
                                                  .append(" characters they need"));
  if (text.size() > expected) throw ReplyError(ReplyProblem::malformed, "PHSR reply has characters after its last handle");
  std::vector<PortHandle> out;
  out.reserve(static_cast<std::size_t>(count));
  for (std::size_t i = 0; i < static_cast<std::size_t>(count); ++i) {
    const long handle = parse_hex(text, 2 + 5 * i, 2);
    const long status = parse_hex(text, 4 + 5 * i, 3);
    if (handle < 0 || status < 0) throw ReplyError(ReplyProblem::malformed, std::string("PHSR entry ").append(std::to_string(i)).append(" is not hex"));
    out.push_back({static_cast<std::uint8_t>(handle), static_cast<std::uint32_t>(status)});
  }
  return out;
}

std::vector<std::string> format_pvwr_lines(std::uint8_t handle, std::span<const std::uint8_t> rom) {
  if (handle == 0) throw og::ArgumentError("PVWR: port handle 0 is not a handle");
  if (rom.empty()) throw og::ArgumentError("PVWR: the tool definition is empty");
  if (rom.size() > kMaxRomBytes) {
    throw og::ArgumentError(std::string("PVWR: the tool definition has ")
                                .append(std::to_string(rom.size()))
                                .append(" bytes, the device accepts at most ")
                                .append(std::to_string(kMaxRomBytes)));
  }
  std::vector<std::string> lines;
  for (std::size_t address = 0; address < rom.size(); address += kPvwrChunkBytes) {
    std::string line = std::string("PVWR:").append(hex(handle, 2)).append(hex(static_cast<unsigned>(address), 4));
    for (std::size_t i = 0; i < kPvwrChunkBytes; ++i) {
      const std::size_t k = address + i;
      line.append(hex(k < rom.size() ? rom[k] : 0U, 2));
    }
    lines.push_back(std::move(line));
  }
  return lines;
}

PvwrChunk parse_pvwr_params(std::string_view params) {
  const std::size_t expected = 2 + 4 + 2 * kPvwrChunkBytes;
  if (params.size() != expected) {
    throw ReplyError(ReplyProblem::malformed, std::string("PVWR parameters have ")
                                                  .append(std::to_string(params.size()))
                                                  .append(" characters, expected ")
                                                  .append(std::to_string(expected)));
  }
  const long handle = parse_hex(params, 0, 2);
  const long address = parse_hex(params, 2, 4);
  if (handle < 0 || address < 0) throw ReplyError(ReplyProblem::malformed, "PVWR handle or address is not hex");
  PvwrChunk chunk;
  chunk.handle = static_cast<std::uint8_t>(handle);
  chunk.address = static_cast<std::uint16_t>(address);
  chunk.bytes.reserve(kPvwrChunkBytes);
  for (std::size_t i = 0; i < kPvwrChunkBytes; ++i) {
    const long b = parse_hex(params, 6 + 2 * i, 2);
    if (b < 0) throw ReplyError(ReplyProblem::malformed, std::string("PVWR data byte ").append(std::to_string(i)).append(" is not hex"));
    chunk.bytes.push_back(static_cast<std::uint8_t>(b));
  }
  return chunk;
}

std::uint8_t parse_phrq_reply(std::string_view reply) {
  const std::string text = check_ascii_reply(reply);
  const long handle = text.size() == 2 ? parse_hex(text, 0, 2) : -1;
  if (handle <= 0) throw ReplyError(ReplyProblem::malformed, std::string("PHRQ reply '").append(text).append("' is not a 2-digit hex port handle"));
  return static_cast<std::uint8_t>(handle);
}

Eigen::Isometry3d BxToolRecord::T_tracker_tool() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q_tracker_tool.normalized().toRotationMatrix();
  T.translation() = t_tracker_tool_mm;
  return T;
}

BxReply parse_bx_reply(std::span<const std::uint8_t> reply, std::uint16_t options) {
  const std::uint16_t known = bx_option::transforms | bx_option::not_normally_reported;
  if ((options & ~known) != 0 || (options & bx_option::transforms) == 0)
    throw ReplyError(ReplyProblem::unsupported, std::string("BX reply option 0x").append(hex(options, 4)).append(" not decoded (only 0001 and 0801)"));
  // A BX command the device rejects is answered in ASCII: "ERRORxx" + CRC + CR.
  if (reply.size() >= 5 && std::string_view(reinterpret_cast<const char*>(reply.data()), 5) == "ERROR")
    check_ascii_reply(std::string_view(reinterpret_cast<const char*>(reply.data()), reply.size()));
  if (reply.size() < 2) throw ReplyError(ReplyProblem::truncated, "BX reply shorter than its start sequence");
  const auto start = static_cast<unsigned>(reply[0] | (reply[1] << 8));
  if (start != 0xA5C4U)
    throw ReplyError(ReplyProblem::bad_start, std::string("BX start sequence 0x").append(hex(start, 4)).append(", expected 0xA5C4"));
  if (reply.size() < 6) throw ReplyError(ReplyProblem::truncated, "BX reply shorter than its 6-byte header");
  const auto length = static_cast<std::size_t>(reply[2] | (reply[3] << 8));
  const auto header_crc = static_cast<std::uint16_t>(reply[4] | (reply[5] << 8));
  if (crc16(reply.first(4)) != header_crc) throw ReplyError(ReplyProblem::bad_crc, "BX header CRC mismatch");
  const std::size_t total = 6 + length + 2;
  if (reply.size() < total)
    throw ReplyError(ReplyProblem::truncated, std::string("BX reply of ")
                                                  .append(std::to_string(reply.size()))
                                                  .append(" bytes, its header announces ")
                                                  .append(std::to_string(total)));
  if (reply.size() > total) throw ReplyError(ReplyProblem::malformed, "BX reply has bytes after its body CRC");
  const std::span<const std::uint8_t> body = reply.subspan(6, length);
  const auto body_crc = static_cast<std::uint16_t>(reply[6 + length] | (reply[7 + length] << 8));
  if (crc16(body) != body_crc) throw ReplyError(ReplyProblem::bad_crc, "BX body CRC mismatch");

  Reader in(body);
  BxReply out;
  const std::uint8_t count = in.u8("the handle count");
  out.tools.reserve(count);
  for (unsigned i = 0; i < count; ++i) {
    BxToolRecord rec;
    rec.handle = in.u8("a handle");
    const std::uint8_t status = in.u8("a handle status");
    if (status != 0x01 && status != 0x02 && status != 0x04)
      throw ReplyError(ReplyProblem::malformed, std::string("unknown BX handle status 0x")
                                                    .append(hex(status, 2))
                                                    .append(" for handle 0x")
                                                    .append(hex(rec.handle, 2)));
    rec.status = static_cast<HandleStatus>(status);
    if (rec.status != HandleStatus::disabled) {
      if (rec.status == HandleStatus::valid) {
        const double q0 = in.f32("a quaternion"), qx = in.f32("a quaternion"), qy = in.f32("a quaternion"),
                     qz = in.f32("a quaternion");
        rec.q_tracker_tool = Eigen::Quaterniond(q0, qx, qy, qz);
        const double tx = in.f32("a translation"), ty = in.f32("a translation"), tz = in.f32("a translation");
        rec.t_tracker_tool_mm = Eigen::Vector3d(tx, ty, tz);
        rec.rms_error_mm = in.f32("an RMS error");
      }
      rec.port_status = in.u32("a port status");
      rec.frame_number = in.u32("a frame number");
    }
    out.tools.push_back(rec);
  }
  out.system_status = in.u16("the system status");
  if (in.left() != 0)
    throw ReplyError(ReplyProblem::malformed, std::string("BX body has ").append(std::to_string(in.left())).append(" bytes after the system status"));
  return out;
}

}  // namespace og::nav::ndi
