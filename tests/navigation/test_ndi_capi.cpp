// NDI Combined API codec: CRC against values printed in the public ndicapi sources and the
// CRC-16/ARC catalogue check value, commands, ASCII replies, PHSR, and BX replies built by an
// independent encoder below (bitwise CRC, memcpy'd floats).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "navigation/ndi_capi.h"

namespace {

using og::nav::ndi::ReplyError;
using og::nav::ndi::ReplyProblem;
namespace ndi = og::nav::ndi;

// Bit-at-a-time CRC-16, reflected polynomial 0xA001, init 0 (independent of the library's table).
std::uint16_t ref_crc(const std::vector<std::uint8_t>& bytes) {
  std::uint16_t crc = 0;
  for (std::uint8_t b : bytes) {
    crc = static_cast<std::uint16_t>(crc ^ b);
    for (int k = 0; k < 8; ++k) crc = (crc & 1) ? static_cast<std::uint16_t>((crc >> 1) ^ 0xA001) : static_cast<std::uint16_t>(crc >> 1);
  }
  return crc;
}
std::uint16_t ref_crc(const std::string& s) { return ref_crc(std::vector<std::uint8_t>(s.begin(), s.end())); }

// The parity formulation of ndicapi's CalcCRC16 macro, restated.
std::uint16_t parity_crc(const std::string& s) {
  static const int odd[16] = {0, 1, 1, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 1, 1, 0};
  unsigned crc = 0;
  for (char c : s) {
    unsigned data = (static_cast<unsigned char>(c) ^ (crc & 0xFF)) & 0xFF;
    crc >>= 8;
    if (odd[data & 0x0F] ^ odd[data >> 4]) crc ^= 0xC001;
    data <<= 6;
    crc ^= data;
    data <<= 1;
    crc ^= data;
  }
  return static_cast<std::uint16_t>(crc & 0xFFFF);
}

std::string with_crc(const std::string& text) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "%04X", ref_crc(text));
  return text + buf + "\r";
}

void put16(std::vector<std::uint8_t>& v, unsigned x) {
  v.push_back(static_cast<std::uint8_t>(x & 0xFF));
  v.push_back(static_cast<std::uint8_t>((x >> 8) & 0xFF));
}
void put32(std::vector<std::uint8_t>& v, std::uint32_t x) {
  for (int i = 0; i < 4; ++i) v.push_back(static_cast<std::uint8_t>((x >> (8 * i)) & 0xFF));
}
void putf(std::vector<std::uint8_t>& v, float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, 4);
  put32(v, u);
}

struct EncTool {
  std::uint8_t handle;
  std::uint8_t status;  // raw byte
  float pose[8];        // q0 qx qy qz tx ty tz rms
  std::uint32_t port_status;
  std::uint32_t frame;
};

// Independent BX encoder: header (start, length, header CRC), body, body CRC.
std::vector<std::uint8_t> encode_bx(const std::vector<EncTool>& tools, std::uint16_t system_status) {
  std::vector<std::uint8_t> body;
  body.push_back(static_cast<std::uint8_t>(tools.size()));
  for (const EncTool& t : tools) {
    body.push_back(t.handle);
    body.push_back(t.status);
    if (t.status == 0x04) continue;
    if (t.status == 0x01)
      for (float f : t.pose) putf(body, f);
    put32(body, t.port_status);
    put32(body, t.frame);
  }
  put16(body, system_status);
  std::vector<std::uint8_t> out;
  put16(out, 0xA5C4);
  put16(out, static_cast<unsigned>(body.size()));
  put16(out, ref_crc(out));
  out.insert(out.end(), body.begin(), body.end());
  put16(out, ref_crc(body));
  return out;
}

template <class F>
ReplyProblem problem_of(F&& f) {
  try {
    f();
  } catch (const ReplyError& e) {
    EXPECT_NE(std::string(e.what()).find("NDI reply: "), std::string::npos) << e.what();
    return e.problem();
  }
  ADD_FAILURE() << "no ReplyError thrown";
  return ReplyProblem::unsupported;
}

const float kS = 0.70710678f;  // sin 45 deg: q of 90 deg about z = (cos45, 0, 0, sin45)

std::vector<EncTool> three_tools() {
  return {{0x0A, 0x01, {kS, 0.f, 0.f, kS, 10.5f, -20.25f, 1500.125f, 0.1875f}, 0x31, 12345},
          {0x0B, 0x02, {}, 0x31 | 0x40, 12345},
          {0x0C, 0x04, {}, 0, 0}};
}

// ---- passive tools: PHRQ / PVWR (expected strings written out by hand) ----

TEST(NdiCapi, PvwrLinesOfAShortRomAreOneZeroPaddedChunk) {
  const std::vector<std::uint8_t> rom = {0x4E, 0x44, 0x49, 0x00, 0xFF, 0x01};
  const std::vector<std::string> lines = ndi::format_pvwr_lines(0x0A, rom);
  ASSERT_EQ(lines.size(), 1u);
  const std::string expected = std::string("PVWR:0A0000") + "4E444900FF01" + std::string(128 - 12, '0');
  EXPECT_EQ(lines[0], expected);
  EXPECT_EQ(lines[0].size(), 5u + 2u + 4u + 128u);
}

TEST(NdiCapi, PvwrLinesAddressEvery64BytesAndPadTheLast) {
  std::vector<std::uint8_t> rom(130);
  for (std::size_t i = 0; i < rom.size(); ++i) rom[i] = static_cast<std::uint8_t>(i);
  const std::vector<std::string> lines = ndi::format_pvwr_lines(0xC3, rom);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[0].substr(0, 11), "PVWR:C30000");
  EXPECT_EQ(lines[1].substr(0, 11), "PVWR:C30040");
  EXPECT_EQ(lines[2].substr(0, 11), "PVWR:C30080");
  EXPECT_EQ(lines[0].substr(11, 8), "00010203");
  EXPECT_EQ(lines[0].substr(11 + 126, 2), "3F");
  EXPECT_EQ(lines[1].substr(11, 4), "4041");
  EXPECT_EQ(lines[2].substr(11), "8081" + std::string(124, '0'));
  // A full 1024-byte image is exactly 16 chunks, the last at 0x03C0.
  const std::vector<std::uint8_t> full(1024, 0xAB);
  const std::vector<std::string> all = ndi::format_pvwr_lines(0x01, full);
  ASSERT_EQ(all.size(), 16u);
  EXPECT_EQ(all.back().substr(0, 11), "PVWR:0103C0");
  std::string ab;
  for (int i = 0; i < 64; ++i) ab += "AB";
  EXPECT_EQ(all.back().substr(11), ab);
  // The whole command line with its CRC, as it goes on the wire.
  const std::string wire = ndi::format_command_line(lines[0]);
  EXPECT_EQ(wire.substr(0, lines[0].size()), lines[0]);
  EXPECT_EQ(wire.size(), lines[0].size() + 5u);
}

TEST(NdiCapi, PvwrRejectsEmptyOversizedAndHandleZero) {
  EXPECT_THROW(ndi::format_pvwr_lines(0x0A, std::vector<std::uint8_t>{}), og::ArgumentError);
  EXPECT_THROW(ndi::format_pvwr_lines(0x0A, std::vector<std::uint8_t>(1025, 1)), og::ArgumentError);
  EXPECT_THROW(ndi::format_pvwr_lines(0x00, std::vector<std::uint8_t>(10, 1)), og::ArgumentError);
  EXPECT_NO_THROW(ndi::format_pvwr_lines(0x0A, std::vector<std::uint8_t>(1024, 1)));
  EXPECT_EQ(ndi::kMaxRomBytes, 1024u);
}

TEST(NdiCapi, PvwrParamsDecodeWhatTheLinesEncode) {
  std::string params = "0B0040";
  for (int i = 0; i < 64; ++i) params += (i % 2 == 0) ? "a5" : "5A";  // lower case is hex too
  const ndi::PvwrChunk c = ndi::parse_pvwr_params(params);
  EXPECT_EQ(c.handle, 0x0B);
  EXPECT_EQ(c.address, 0x0040);
  ASSERT_EQ(c.bytes.size(), 64u);
  EXPECT_EQ(c.bytes[0], 0xA5);
  EXPECT_EQ(c.bytes[1], 0x5A);
  EXPECT_EQ(c.bytes[63], 0x5A);
  EXPECT_THROW(ndi::parse_pvwr_params(params.substr(1)), ReplyError);
  std::string bad = params;
  bad[20] = 'G';
  EXPECT_THROW(ndi::parse_pvwr_params(bad), ReplyError);
}

TEST(NdiCapi, PhrqReplyIsTheHandle) {
  EXPECT_EQ(ndi::kPhrqPassiveLine, "PHRQ:*********1****");
  EXPECT_EQ(ndi::parse_phrq_reply("0A30D4\r"), 0x0A);  // CRC-16/ARC of "0A" = 0x30D4 (computed by hand)
  try {
    ndi::parse_phrq_reply("0A30D5\r");
    FAIL() << "bad CRC accepted";
  } catch (const ReplyError& e) {
    EXPECT_EQ(e.problem(), ReplyProblem::bad_crc);
  }
  try {
    ndi::parse_phrq_reply("ERROR2E2CC3\r");
    FAIL() << "device error accepted";
  } catch (const ReplyError& e) {
    EXPECT_EQ(e.problem(), ReplyProblem::device_error);
    EXPECT_EQ(e.device_code(), 0x2E);
  }
  const std::string okay = std::string("OKAY") + "A896\r";  // not a handle
  EXPECT_THROW(ndi::parse_phrq_reply(okay), ReplyError);
}

}  // namespace

TEST(NdiCapi, Crc16KnownValuesFromNdicapiSources) {
  // Strings and CRCs that ndicapi.cxx sends/expects verbatim: "INIT:E3A5", "OKAYA896",
  // "RESETBE6F", "GETINFO:Features.Firmware.Version0492"; CRC-16/ARC check value 0xBB3D.
  EXPECT_EQ(ndi::crc16(std::string_view("INIT:")), 0xE3A5);
  EXPECT_EQ(ndi::crc16(std::string_view("OKAY")), 0xA896);
  EXPECT_EQ(ndi::crc16(std::string_view("RESET")), 0xBE6F);
  EXPECT_EQ(ndi::crc16(std::string_view("GETINFO:Features.Firmware.Version")), 0x0492);
  EXPECT_EQ(ndi::crc16(std::string_view("123456789")), 0xBB3D);
}

TEST(NdiCapi, Crc16MatchesBitwiseAndParityReferences) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 200; ++trial) {
    std::string s(static_cast<std::size_t>(rng() % 64), '\0');
    for (char& c : s) c = static_cast<char>(rng() & 0xFF);
    EXPECT_EQ(ndi::crc16(std::string_view(s)), ref_crc(s));
    EXPECT_EQ(ndi::crc16(std::string_view(s)), parity_crc(s));
    // running CRC over two pieces equals the CRC of the whole
    const std::size_t cut = s.empty() ? 0 : rng() % s.size();
    EXPECT_EQ(ndi::crc16(std::string_view(s).substr(cut), ndi::crc16(std::string_view(s).substr(0, cut))), ref_crc(s));
  }
}

TEST(NdiCapi, FormatsKnownCommands) {
  EXPECT_EQ(ndi::format_command_line("INIT "), "INIT:E3A5\r");
  EXPECT_EQ(ndi::format_command("INIT", ""), "INIT:E3A5\r");
  EXPECT_EQ(ndi::format_command("GETINFO", "Features.Firmware.Version"), "GETINFO:Features.Firmware.Version0492\r");
  for (const char* line : {"COMM 50000", "PHSR 00", "PINIT 0A", "PENA 0AD", "TSTART ", "BX 0801", "TSTOP "}) {
    std::string text(line);
    const std::size_t sp = text.find(' ');
    const std::string expected = with_crc(text.substr(0, sp) + ":" + text.substr(sp + 1));
    EXPECT_EQ(ndi::format_command_line(line), expected) << line;
  }
  EXPECT_EQ(ndi::format_command_line("PENA:0AD\r"), ndi::format_command("PENA", "0AD"));
}

TEST(NdiCapi, RejectsBadCommands) {
  EXPECT_THROW(ndi::format_command("", "x"), og::ArgumentError);
  EXPECT_THROW(ndi::format_command("pena", "0AD"), og::ArgumentError);
  EXPECT_THROW(ndi::format_command("PENA", "0A\rD"), og::ArgumentError);
}

TEST(NdiCapi, AsciiRepliesOkayCrcAndErrors) {
  EXPECT_NO_THROW(ndi::expect_okay("OKAYA896\r"));
  EXPECT_EQ(ndi::check_ascii_reply("RESETBE6F\r"), "RESET");
  EXPECT_EQ(problem_of([] { ndi::expect_okay("OKAYA897\r"); }), ReplyProblem::bad_crc);
  EXPECT_EQ(problem_of([] { ndi::expect_okay("OKAZA896\r"); }), ReplyProblem::bad_crc);
  EXPECT_EQ(problem_of([] { ndi::expect_okay("OK\r"); }), ReplyProblem::truncated);
  EXPECT_EQ(problem_of([] { ndi::expect_okay(with_crc("RESET")); }), ReplyProblem::malformed);
  try {
    ndi::expect_okay(with_crc("ERROR0D"));
    FAIL();
  } catch (const ReplyError& e) {
    EXPECT_EQ(e.problem(), ReplyProblem::device_error);
    EXPECT_EQ(e.device_code(), 0x0D);
    EXPECT_NE(std::string(e.what()).find("no tool assigned to the selected port handle"), std::string::npos) << e.what();
  }
  EXPECT_EQ(ndi::error_message(0x01), "invalid command");
  EXPECT_EQ(ndi::error_message(0x04), "invalid CRC calculated for command");
  EXPECT_EQ(ndi::error_message(0x0C), "command is invalid while in the current mode");
  EXPECT_EQ(ndi::error_message(0xF1), "too much environmental infrared");
  EXPECT_EQ(ndi::error_message(0x77), "unrecognized error code 0x77");
}

TEST(NdiCapi, ParsesPhsrReply) {
  const auto handles = ndi::parse_phsr_reply(with_crc("030A01F0B0310C000"));
  ASSERT_EQ(handles.size(), 3U);
  EXPECT_EQ(handles[0].handle, 0x0A);
  EXPECT_EQ(handles[0].status, 0x01FU);
  EXPECT_EQ(handles[1].handle, 0x0B);
  EXPECT_EQ(handles[1].status, 0x031U);
  EXPECT_TRUE(handles[1].status & ndi::port_status::enabled);
  EXPECT_EQ(handles[2].status, 0U);
  EXPECT_TRUE(ndi::parse_phsr_reply(with_crc("00")).empty());
  EXPECT_EQ(problem_of([] { ndi::parse_phsr_reply(with_crc("030A01F0B031")); }), ReplyProblem::truncated);
  EXPECT_EQ(problem_of([] { ndi::parse_phsr_reply(with_crc("01ZZ01F")); }), ReplyProblem::malformed);
}

TEST(NdiCapi, ParsesEncodedBxReply) {
  const std::vector<std::uint8_t> bytes = encode_bx(three_tools(), 0x0041);
  const ndi::BxReply r = ndi::parse_bx_reply(bytes, 0x0801);
  ASSERT_EQ(r.tools.size(), 3U);
  EXPECT_EQ(r.system_status, 0x0041);
  const ndi::BxToolRecord& a = r.tools[0];
  EXPECT_EQ(a.handle, 0x0A);
  EXPECT_EQ(a.status, ndi::HandleStatus::valid);
  EXPECT_EQ(a.q_tracker_tool.w(), static_cast<double>(kS));
  EXPECT_EQ(a.q_tracker_tool.z(), static_cast<double>(kS));
  EXPECT_EQ(a.q_tracker_tool.x(), 0.0);
  EXPECT_EQ(a.t_tracker_tool_mm, Eigen::Vector3d(10.5, -20.25, 1500.125));  // exact in float
  EXPECT_EQ(a.rms_error_mm, 0.1875);
  EXPECT_EQ(a.port_status, 0x31U);
  EXPECT_EQ(a.frame_number, 12345U);
  // 90 deg about z: (1, 2, 3) -> (-2, 1, 3), then + t
  const Eigen::Vector3d p = a.T_tracker_tool() * Eigen::Vector3d(1, 2, 3);
  EXPECT_NEAR((p - Eigen::Vector3d(10.5 - 2, -20.25 + 1, 1500.125 + 3)).norm(), 0.0, 1e-6);
  EXPECT_EQ(r.tools[1].status, ndi::HandleStatus::missing);
  EXPECT_TRUE(r.tools[1].port_status & ndi::port_status::out_of_volume);
  EXPECT_EQ(r.tools[1].frame_number, 12345U);
  EXPECT_EQ(r.tools[2].status, ndi::HandleStatus::disabled);
  EXPECT_EQ(r.tools[2].handle, 0x0C);
  // No tools at all
  EXPECT_TRUE(ndi::parse_bx_reply(encode_bx({}, 0)).tools.empty());
}

TEST(NdiCapi, BxCrcOverWholeReplyEqualsBodyCrc) {
  // ndicapi checks the BX CRC over header + body; with CRC-16/ARC a message followed by its own
  // CRC (little-endian) leaves remainder 0, so both readings agree: check that on our encoding.
  const std::vector<std::uint8_t> bytes = encode_bx(three_tools(), 0);
  const std::vector<std::uint8_t> all_but_crc(bytes.begin(), bytes.end() - 2);
  EXPECT_EQ(ref_crc(all_but_crc), static_cast<std::uint16_t>(bytes[bytes.size() - 2] | (bytes.back() << 8)));
}

TEST(NdiCapi, BxReplyErrors) {
  const std::vector<std::uint8_t> good = encode_bx(three_tools(), 0);
  auto parse = [](std::vector<std::uint8_t> b, std::uint16_t opt = 0x0001) { return [b, opt] { ndi::parse_bx_reply(b, opt); }; };
  {
    auto b = good;
    b[10] ^= 0x01;  // inside the first quaternion
    EXPECT_EQ(problem_of(parse(b)), ReplyProblem::bad_crc);
  }
  {
    auto b = good;
    b[4] ^= 0xFF;  // header CRC
    EXPECT_EQ(problem_of(parse(b)), ReplyProblem::bad_crc);
  }
  {
    auto b = good;
    b.back() ^= 0x80;  // body CRC
    EXPECT_EQ(problem_of(parse(b)), ReplyProblem::bad_crc);
  }
  EXPECT_EQ(problem_of(parse({good.begin(), good.end() - 3})), ReplyProblem::truncated);
  EXPECT_EQ(problem_of(parse({good.begin(), good.begin() + 4})), ReplyProblem::truncated);
  {
    auto b = good;
    b[0] = 0xC5;
    EXPECT_EQ(problem_of(parse(b)), ReplyProblem::bad_start);
  }
  {
    auto b = good;
    b.push_back(0);
    EXPECT_EQ(problem_of(parse(b)), ReplyProblem::malformed);
  }
  {
    auto tools = three_tools();
    tools[1].status = 0x03;  // not valid/missing/disabled; CRCs are right
    EXPECT_EQ(problem_of(parse(encode_bx(tools, 0))), ReplyProblem::malformed);
  }
  {
    // Header says N records' worth of bytes but the body is shorter than its records need.
    std::vector<std::uint8_t> body = {2, 0x0A, 0x01, 0, 0};
    std::vector<std::uint8_t> b;
    put16(b, 0xA5C4);
    put16(b, static_cast<unsigned>(body.size()));
    put16(b, ref_crc(b));
    b.insert(b.end(), body.begin(), body.end());
    put16(b, ref_crc(body));
    EXPECT_EQ(problem_of(parse(b)), ReplyProblem::malformed);
  }
  {
    const std::string err = with_crc("ERROR0C");
    EXPECT_EQ(problem_of(parse(std::vector<std::uint8_t>(err.begin(), err.end()))), ReplyProblem::device_error);
  }
  EXPECT_EQ(problem_of(parse(good, 0x0003)), ReplyProblem::unsupported);
}
